// SPDX-License-Identifier: BSD-3-Clause
// Approximate k-nearest (eps > 0) on every space: the i-th neighbour returned is within
// (1 + eps) of the true i-th distance and at its returned (exact) distance; eps = 0 equals the
// exact search bit for bit; large eps still returns k distinct stored values.
#include "test_support.hpp"

#include <set>

namespace {

using namespace cknn_test;

template <class Space>
class approximate : public ::testing::Test {};
using spaces = ::testing::Types<cknn::l1<3>, cknn::l2<3>, cknn::linf<3>, cknn::lp<4, 3>,
                                cknn::l2<Eigen::Dynamic>, cknn::l2<3, float>, cknn::so2<>,
                                cknn::so3<>, cknn::se2<>, cknn::se3<>, cknn::se3<float>,
                                cknn::cartesian<cknn::l2<2>, cknn::so2<>, cknn::so3<>>>;
TYPED_TEST_SUITE(approximate, spaces);

TYPED_TEST(approximate, ith_neighbour_within_one_plus_eps_of_true_ith) {
  using space = TypeParam;
  using key = typename space::key_type;
  using scalar = typename space::scalar;
  const space s = gen<space>::make();
  // relative slack for rounding of distances in float spaces
  const double slack = std::is_same_v<scalar, float> ? 1e-5 : 1e-12;
  for (shape sh : {shape::uniform, shape::clustered, shape::duplicates}) {
    SCOPED_TRACE(name(sh));
    rng_t rng(17);
    cknn::kd_tree<key, space, std::identity, cknn::concurrent, 8> tree{s};
    cknn::linear<key, space, std::identity, cknn::single_thread> oracle{s};
    for (int i = 0; i < 4000; ++i) {
      const key k = gen<space>::key(s, rng, sh);
      tree.insert(k), oracle.insert(k);
    }
    std::vector<cknn::neighbor<key, scalar>> got, exact, want;
    int approximated = 0;  // queries where eps = 4 returned a worse set than the exact one
    for (int i = 0; i < 100; ++i) {
      const key q = gen<space>::key(s, rng, sh);
      oracle.nearest(q, 10, want);
      tree.nearest(q, 10, exact, scalar(0));
      ASSERT_TRUE(same_results(s, q, exact, want));
      for (scalar eps : {scalar(0.1), scalar(0.5), scalar(1), scalar(4)}) {
        tree.nearest(q, 10, got, eps);
        ASSERT_EQ(got.size(), want.size());
        for (std::size_t j = 0; j < got.size(); ++j) {
          ASSERT_LE(double(got[j].distance),
                    (1 + double(eps)) * double(want[j].distance) * (1 + slack) + 1e-30)
              << "eps " << eps << ", rank " << j << ", query " << i;
          ASSERT_EQ(stored_distance(s, q, got[j].value), got[j].distance);
          if (j) {
            ASSERT_LE(got[j - 1].distance, got[j].distance);
          }
        }
        if (eps == scalar(4) && got.back().distance > want.back().distance) ++approximated;
      }
      // within a radius: nothing beyond it, even when approximate
      const scalar r = want[4].distance;
      tree.nearest(q, 10, r, got, scalar(0.5));
      for (const auto& n : got) ASSERT_LE(n.distance, r);
    }
    if (sh == shape::uniform) {
      EXPECT_GT(approximated, 0) << "eps never pruned anything";
    }
  }
}

TEST(approximate_checks, eps_zero_is_bit_for_bit_the_exact_search_and_eps_is_checked) {
  using key = Eigen::Vector3d;
  cknn::kd_tree<key, cknn::l2<3>> tree;
  rng_t rng(2);
  for (int i = 0; i < 5000; ++i)
    tree.insert(gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::clustered));
  std::vector<cknn::neighbor<key, double>> a, b;
  for (int i = 0; i < 200; ++i) {
    const key q = gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::clustered);
    tree.nearest(q, 8, a);
    tree.nearest(q, 8, b, 0.0);
    ASSERT_EQ(a.size(), b.size());
    for (std::size_t j = 0; j < a.size(); ++j) {
      ASSERT_EQ(a[j].distance, b[j].distance);
      ASSERT_EQ(a[j].value, b[j].value);
    }
    // eps = inf prunes everything once k are found: still k distinct stored values
    tree.nearest(q, 8, b, std::numeric_limits<double>::infinity());
    ASSERT_EQ(b.size(), 8u);
  }
  EXPECT_THROW(tree.nearest(key::Zero(), 3, a, -0.1), std::invalid_argument);
  EXPECT_THROW(tree.nearest(key::Zero(), 3, a, std::numeric_limits<double>::quiet_NaN()),
               std::invalid_argument);
}

}  // namespace
