// SPDX-License-Identifier: BSD-3-Clause
// Properties of every space: d(a, a) = 0, symmetry, triangle inequality, q ~ -q on SO(3), and the
// region bound never exceeding the true distance to any key in the region (random regions,
// random queries, both quaternion signs).
#include <cknn/detail/kd/layout.hpp>

#include "test_support.hpp"

namespace {

using namespace cknn_test;

template <class Space>
class space_properties : public ::testing::Test {};
using spaces =
    ::testing::Types<cknn::l1<3>, cknn::l2<3>, cknn::linf<3>, cknn::lp<4, 3>,
                     cknn::l2<Eigen::Dynamic>, cknn::l2<3, float>, cknn::so2<>, cknn::so2<float>,
                     cknn::so3<>, cknn::so3<float>, cknn::se2<>, cknn::se3<>, cknn::se3<float>,
                     cknn::cartesian<cknn::l1<2>, cknn::so2<>, cknn::so3<>>,
                     cknn::cartesian<cknn::so3<>, cknn::l2<2>>, arm::joint_space<3>,
                     cknn::lp_norm<3>, cknn::lp_norm<Eigen::Dynamic>, cknn::torus<3>,
                     cknn::torus<Eigen::Dynamic>, cknn::torus<2, float>>;
TYPED_TEST_SUITE(space_properties, spaces);

TYPED_TEST(space_properties, metric_axioms_hold) {
  using scalar = typename TypeParam::scalar;
  const TypeParam s = gen<TypeParam>::make();
  const scalar tol = std::is_same_v<scalar, float> ? scalar(1e-4) : scalar(1e-9);
  rng_t rng(11);
  for (shape sh : all_shapes) {
    for (int i = 0; i < 300; ++i) {
      const auto a = gen<TypeParam>::key(s, rng, sh), b = gen<TypeParam>::key(s, rng, sh),
                 c = gen<TypeParam>::key(s, rng, sh);
      EXPECT_EQ(stored_distance(s, a, a), 0) << name(sh);
      EXPECT_EQ(stored_distance(s, a, b), stored_distance(s, b, a)) << name(sh);
      EXPECT_GE(stored_distance(s, a, b), 0);
      EXPECT_LE(stored_distance(s, a, c), stored_distance(s, a, b) + stored_distance(s, b, c) + tol)
          << name(sh);
      EXPECT_NEAR(s.distance(a, b), stored_distance(s, a, b), tol)
          << "public and stored forms agree";
    }
  }
}

/// The capped distance a leaf scan uses: a key at exactly the cap, or within it, is never rejected
/// (answered as the uncapped distance, bit for bit), and one beyond it never comes back within
/// it. Pairs of every shape, including identical and antipodal keys (distance 0) and orthogonal
/// quaternions (the largest SO(3) distance); caps at the distance, one ulp either side, and far.
TYPED_TEST(space_properties, capped_distance_keeps_every_key_within_the_cap) {
  using scalar = typename TypeParam::scalar;
  const TypeParam s = gen<TypeParam>::make();
  rng_t rng(17);
  std::vector<scalar> x(s.dimension()), y(s.dimension());
  const scalar inf = std::numeric_limits<scalar>::infinity();
  for (shape sh : all_shapes) {
    for (int i = 0; i < 2000; ++i) {
      s.encode(gen<TypeParam>::key(s, rng, sh), x.data());
      if (i % 5 == 0)
        y = x;  // identical keys: distance 0, at a cap of 0
      else
        s.encode(gen<TypeParam>::key(s, rng, sh), y.data());
      const scalar rd = s.rdistance(x.data(), y.data());
      for (scalar cap : {rd, std::nextafter(rd, inf), rd * 2, inf}) {
        ASSERT_EQ(cknn::detail::reduced_distance(s, x.data(), y.data(), cap), rd)
            << name(sh) << " pair " << i << " cap " << cap;
      }
      if (rd > 0) {
        const scalar below = std::nextafter(rd, scalar(0));
        ASSERT_GT(cknn::detail::reduced_distance(s, x.data(), y.data(), below), below)
            << name(sh) << " pair " << i;
      }
    }
  }
}

/// The floor a cartesian product filters with: a lower bound on the squared distance, in every
/// space that offers one, at its edges too (identical and antipodal keys).
template <class Space>
class floored_space : public ::testing::Test {};
using floored_spaces = ::testing::Types<cknn::l2<3>, cknn::l2<Eigen::Dynamic>, cknn::l2<3, float>,
                                        cknn::so3<>, cknn::so3<float>>;
TYPED_TEST_SUITE(floored_space, floored_spaces);

TYPED_TEST(floored_space, distance_floor_never_exceeds_the_squared_distance) {
  using scalar = typename TypeParam::scalar;
  const TypeParam s = gen<TypeParam>::make();
  rng_t rng(19);
  std::vector<scalar> x(s.dimension()), y(s.dimension());
  for (shape sh : all_shapes) {
    for (int i = 0; i < 2000; ++i) {
      s.encode(gen<TypeParam>::key(s, rng, sh), x.data());
      if (i % 5 == 0)
        y = x;
      else
        s.encode(gen<TypeParam>::key(s, rng, sh), y.data());
      const scalar d = s.unreduce(s.rdistance(x.data(), y.data()));
      // the floor may carry the rounding of a squared distance: a few ulps of it
      ASSERT_LE(s.distance_floor_sq(x.data(), y.data()),
                d * d * (1 + 8 * std::numeric_limits<scalar>::epsilon()))
          << name(sh) << " pair " << i;
    }
  }
}

/// Builds regions the way the tree does -- boxes grown with the tree's own region code, inside
/// the volumes a random number of volume splits would enter -- and checks bound <= distance for
/// random queries, and that the proposed split axis is a coordinate of the region point.
TYPED_TEST(space_properties, region_bound_never_exceeds_the_distance) {
  using scalar = typename TypeParam::scalar;
  using cell = cknn::detail::cell<scalar, cknn::detail::no_atomics>;
  const TypeParam s = gen<TypeParam>::make();
  rng_t rng(23);
  const std::size_t dim = s.dimension(), rpn = s.region_point_size();
  const std::size_t box = cknn::detail::box_size_of(s);
  ASSERT_LE(box, rpn);
  auto volume_axis = [&](std::size_t axis) { return cknn::detail::kd::is_volume_axis(s, axis); };
  for (shape sh : all_shapes) {
    for (int trial = 0; trial < 60; ++trial) {
      // Keys of one region: a random sample, restricted to one volume per component after the
      // volume splits (as a subtree below a volume node would be).
      std::vector<std::vector<scalar>> flats, rps;
      std::vector<std::int8_t> ctx(
          std::max<std::size_t>(1, cknn::detail::context_size_of<TypeParam>()));
      cknn::detail::kd::clear_context(s, ctx.data());
      std::vector<cell> cells(2 * box);
      cknn::detail::kd::clear_box<0>(cells.data(), box);
      const bool enter = trial % 2 == 1;
      std::vector<scalar> first(dim), first_rp(rpn);
      s.encode(gen<TypeParam>::key(s, rng, sh), first.data());
      s.to_region_point(first.data(), first_rp.data());
      if constexpr (cknn::declares<TypeParam>(cknn::feature::volumes)) {
        if (enter)
          for (std::size_t axis = 0; axis < rpn; ++axis)
            if (volume_axis(axis))
              s.enter_volume(ctx.data(), axis,
                             static_cast<int>(cknn::detail::kd::volume_of(axis, first_rp.data())));
      }
      for (int i = 0; i < 200 && flats.size() < 12; ++i) {
        std::vector<scalar> f(dim), rp(rpn);
        s.encode(gen<TypeParam>::key(s, rng, sh), f.data());
        s.to_region_point(f.data(), rp.data());
        bool same_volume = true;
        if (enter)
          for (std::size_t axis = 0; axis < rpn; ++axis)
            if (volume_axis(axis)) same_volume = same_volume && rp[axis] == first_rp[axis];
        if (!same_volume) continue;
        cknn::detail::kd::grow_box<0>(cells.data(), box, rp.data());
        const cknn::detail::kd::cell_region<scalar, cell, 0> region{cells.data(), ctx.data(), box};
        ASSERT_TRUE(cknn::detail::kd::box_contains(region, box, rp.data()));
        flats.push_back(f);
        rps.push_back(rp);
      }
      ASSERT_FALSE(flats.empty());
      const cknn::detail::kd::cell_region<scalar, cell, 0> region{cells.data(), ctx.data(), box};
      ASSERT_LT(s.best_split(region).axis, rpn);
      for (int qi = 0; qi < 40; ++qi) {
        std::vector<scalar> q(dim);
        if (qi % 4 == 0) {
          q = flats[rng() % flats.size()];  // a stored key: bound must be 0 (up to slack)
        } else {
          s.encode(gen<TypeParam>::key(s, rng, qi % 4 == 1 ? shape::uniform : sh), q.data());
        }
        const scalar bound = s.unreduce(s.region_rbound(region, q.data()));
        scalar nearest = std::numeric_limits<scalar>::infinity();
        for (const auto& f : flats)
          nearest = std::min(nearest, s.unreduce(s.rdistance(q.data(), f.data())));
        ASSERT_LE(bound, nearest) << name(sh) << " trial " << trial << " query " << qi;
      }
    }
  }
}

TEST(so3, a_quaternion_and_its_negative_are_the_same_rotation) {
  const cknn::so3<> s;
  rng_t rng(3);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Quaterniond q = gen<cknn::so3<>>::uniform(rng);
    Eigen::Quaterniond nq = q;
    nq.coeffs() = -q.coeffs();
    EXPECT_EQ(s.distance(q, nq), 0);
    EXPECT_EQ(s.distance(q, q), 0);
    const Eigen::Quaterniond r = gen<cknn::so3<>>::uniform(rng);
    EXPECT_EQ(s.distance(q, r), s.distance(nq, r));
    EXPECT_LE(s.distance(q, r), std::numbers::pi / 2);
    EXPECT_NEAR(s.distance(q, r), std::acos(std::min(1.0, std::abs(q.coeffs().dot(r.coeffs())))),
                1e-7);
  }
}

TEST(so3, distance_is_accurate_for_tiny_angles) {
  const cknn::so3<> s;
  const double angle = 1e-9;  // rotation by 2e-9 rad about z: half-angle 1e-9
  const Eigen::Quaterniond a = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond b(std::cos(angle), 0, 0, std::sin(angle));
  EXPECT_NEAR(s.distance(a, b), angle, 1e-20);  // acos(|a.b|) would give 0 here
}

TEST(so3, volume_of_border_quaternion_is_the_first_largest_component) {
  const double h = std::sqrt(0.5);
  const double p[4] = {0, h, -h, 0};  // x, y, z, w: |y| == |z|
  EXPECT_EQ(cknn::so3<>::volume_of(p), 1);
}

TEST(so2, wraps_around) {
  const cknn::so2<> s;
  EXPECT_NEAR(s.distance(3.0, -3.0), 2 * std::numbers::pi - 6, 1e-12);
  EXPECT_NEAR(s.distance(0.5, 0.5 + 8 * std::numbers::pi), 0, 1e-12);
  EXPECT_NEAR(s.distance(-std::numbers::pi, std::numbers::pi), 0, 1e-12);
}

TEST(cartesian, distance_is_the_weighted_sum) {
  const cknn::se3<> s{2.0, 100.0};
  const Eigen::Quaterniond a = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond b(Eigen::AngleAxisd(0.5, Eigen::Vector3d::UnitX()));
  const double d = s.distance({Eigen::Vector3d(0, 0, 0), a}, {Eigen::Vector3d(3, 4, 0), b});
  EXPECT_NEAR(d, 2 * 5 + 100 * 0.25, 1e-12);  // so3 distance = half the rotation angle
  EXPECT_EQ(s.weight(1), 100.0);
}

/// SE(3) at its largest rotation distance (orthogonal quaternions, pi/2) and with the rotation
/// alone or the position alone: a cap at exactly the distance keeps the key, one ulp below it
/// rejects or returns the same distance.
TEST(cartesian, capped_distance_at_the_largest_rotation_distance) {
  const cknn::se3<> s{1.0, 100.0};
  using key = cknn::se3<>::key_type;
  const Eigen::Quaterniond id = Eigen::Quaterniond::Identity();
  const Eigen::Quaterniond half_turn(0, 1, 0, 0);  // orthogonal to the identity: pi/2 apart
  const Eigen::Quaterniond tilted(Eigen::AngleAxisd(3.0, Eigen::Vector3d(1, 2, 3).normalized()));
  const std::vector<std::pair<key, key>> pairs = {
      {{Eigen::Vector3d(0, 0, 0), id}, {Eigen::Vector3d(0, 0, 0), half_turn}},
      {{Eigen::Vector3d(1, -2, 3), id}, {Eigen::Vector3d(-4, 5, 0.5), half_turn}},
      {{Eigen::Vector3d(0, 0, 0), tilted}, {Eigen::Vector3d(0, 0, 0), id}},
      {{Eigen::Vector3d(250, 0, 0), id}, {Eigen::Vector3d(-250, 0, 0), id}},
  };
  std::vector<double> x(7), y(7);
  for (const auto& [a, b] : pairs) {
    s.encode(a, x.data());
    s.encode(b, y.data());
    const double rd = s.rdistance(x.data(), y.data());
    EXPECT_EQ(cknn::detail::reduced_distance(s, x.data(), y.data(), rd), rd);
    EXPECT_GT(cknn::detail::reduced_distance(s, x.data(), y.data(), std::nextafter(rd, 0.0)),
              std::nextafter(rd, 0.0));
  }
  s.encode(pairs[0].first, x.data());
  s.encode(pairs[0].second, y.data());
  EXPECT_NEAR(s.rdistance(x.data(), y.data()), 100 * std::numbers::pi / 2, 1e-12);
}

TEST(lp, dynamic_dimension_comes_from_the_constructor) {
  const cknn::l2<Eigen::Dynamic> s{7};
  EXPECT_EQ(s.dimension(), 7u);
  Eigen::VectorXd a = Eigen::VectorXd::Zero(7), b = Eigen::VectorXd::Ones(7);
  EXPECT_NEAR(s.distance(a, b), std::sqrt(7.0), 1e-12);
  const cknn::lp<2, 3> p3;
  EXPECT_NEAR(p3.distance(Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 2)), std::cbrt(9.0), 1e-12);
  const cknn::linf<2> inf;
  EXPECT_EQ(inf.distance(Eigen::Vector2d(0, 0), Eigen::Vector2d(-1, 2)), 2.0);
}

static_assert(cknn::space<cknn::l2<3>> && cknn::space<cknn::so3<float>> &&
              cknn::space<cknn::se3<>> && cknn::space<cknn::l2<Eigen::Dynamic>> &&
              cknn::space<cknn::se2<float>>);

}  // namespace

namespace {

/// lp_norm agrees with the compile-time spaces at p = 1, 2, 3 and +inf, to rounding.
TEST(lp_norm, equals_the_fixed_exponent_spaces) {
  rng_t rng(5);
  std::uniform_real_distribution<double> u(-3, 3);
  const double inf = std::numeric_limits<double>::infinity();
  const cknn::lp_norm<3> p1{1.0}, p2{2.0}, p3{3.0}, pinf{inf};
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d a{u(rng), u(rng), u(rng)}, b{u(rng), u(rng), u(rng)};
    EXPECT_DOUBLE_EQ(p1.distance(a, b), cknn::l1<3>{}.distance(a, b));
    EXPECT_DOUBLE_EQ(p2.distance(a, b), cknn::l2<3>{}.distance(a, b));
    EXPECT_DOUBLE_EQ(p3.distance(a, b), (cknn::lp<3, 3>{}.distance(a, b)));
    EXPECT_DOUBLE_EQ(pinf.distance(a, b), cknn::linf<3>{}.distance(a, b));
  }
}

/// The torus distance is the L^p norm of the nearest image: min over shifts by whole periods.
TEST(torus, distance_is_that_of_the_nearest_image) {
  rng_t rng(9);
  std::uniform_real_distribution<double> u(-20, 20);
  const Eigen::Vector2d periods{10, 4};
  for (double p : {1.0, 2.0, 2.5, std::numeric_limits<double>::infinity()}) {
    const cknn::torus<2> s{periods, p};
    const cknn::lp_norm<2> flat{p};
    for (int i = 0; i < 500; ++i) {
      const Eigen::Vector2d a{u(rng), u(rng)}, b{u(rng), u(rng)};
      double best = std::numeric_limits<double>::infinity();
      for (int x = -5; x <= 5; ++x)
        for (int y = -12; y <= 12; ++y)
          best =
              std::min(best, flat.distance(a, b + Eigen::Vector2d{x * periods[0], y * periods[1]}));
      EXPECT_NEAR(s.distance(a, b), best, 1e-9) << "p " << p;
    }
  }
  EXPECT_DOUBLE_EQ((cknn::torus<2>{periods}.distance({0.5, 1}, {9.5, 1})), 1.0);  // across the wrap
}

}  // namespace
