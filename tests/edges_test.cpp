// SPDX-License-Identifier: BSD-3-Clause
// The metric's edges and the API's: SO(3) distances at exact angles (0, pi/4, pi/2, q against -q)
// and radius queries at exactly those distances in so3 and se3; moving trees; a k that is not an
// integer does not compile.
#include <concepts>
#include <numbers>

#include "test_support.hpp"

namespace {

using cknn_test::same_results;

constexpr double half_pi = std::numbers::pi / 2;
constexpr double quarter_pi = std::numbers::pi / 4;

// Eigen's constructor takes (w, x, y, z).
const Eigen::Quaterniond identity{1, 0, 0, 0};
const Eigen::Quaterniond half_turn_x{0, 1, 0, 0};  // orthogonal to the identity: d = pi/2
const double r = std::sqrt(0.5);
const Eigen::Quaterniond quarter_turn_x{r, r, 0, 0};  // d = acos(sqrt(1/2)) = pi/4

TEST(so3_edges, exact_angles_are_exact) {
  const cknn::so3<> s;
  EXPECT_EQ(s.distance(identity, identity), 0);
  EXPECT_EQ(s.distance(identity, Eigen::Quaterniond(-1, 0, 0, 0)), 0)
      << "q and -q are one rotation";
  EXPECT_EQ(s.distance(half_turn_x, Eigen::Quaterniond(0, -1, 0, 0)), 0);
  EXPECT_EQ(s.distance(identity, half_turn_x), half_pi) << "orthogonal quaternions";
  EXPECT_EQ(s.distance(Eigen::Quaterniond(0, 0, 1, 0), Eigen::Quaterniond(0, 0, 0, -1)), half_pi);
  // acos|a.b| to an ulp where it is well conditioned.
  const double d = s.distance(identity, quarter_turn_x);
  EXPECT_LE(std::abs(d - std::acos(r)), 2 * std::numeric_limits<double>::epsilon()) << d;
  EXPECT_LE(d, quarter_pi);
}

TEST(so3_edges, no_distance_exceeds_half_pi) {
  const cknn::so3<> s;
  cknn_test::rng_t rng(5);
  for (int i = 0; i < 20000; ++i) {
    // Orthogonal pairs, and pairs a few ulps from orthogonal.
    const Eigen::Quaterniond a = cknn_test::gen<cknn::so3<>>::uniform(rng);
    Eigen::Vector4d v = Eigen::Vector4d::Random();
    v -= v.dot(a.coeffs()) * a.coeffs();
    const Eigen::Quaterniond b(Eigen::Vector4d(v.normalized()));
    EXPECT_LE(s.distance(a, b), half_pi);
    EXPECT_GE(s.distance(a, b), half_pi - 1e-12);
  }
}

template <class Tree>
std::vector<typename Tree::neighbor_type> within(const Tree& t, const typename Tree::key_type& q,
                                                 double radius) {
  std::vector<typename Tree::neighbor_type> out;
  t.within(q, radius, out);
  return out;
}

TEST(so3_edges, radius_queries_include_keys_at_exactly_the_radius) {
  cknn::kd_tree<Eigen::Quaterniond, cknn::so3<>> tree;
  cknn::linear<Eigen::Quaterniond, cknn::so3<>> oracle;
  for (const auto& q : {identity, half_turn_x, quarter_turn_x, Eigen::Quaterniond(-1, 0, 0, 0)}) {
    tree.insert(q);
    oracle.insert(q);
  }
  cknn_test::rng_t rng(9);
  for (int i = 0; i < 200; ++i) {  // enough other keys that the tree has branches
    const auto q = cknn_test::gen<cknn::so3<>>::uniform(rng);
    tree.insert(q);
    oracle.insert(q);
  }
  const cknn::so3<> s;
  EXPECT_EQ(within(tree, identity, half_pi).size(), 204u)
      << "pi/2, the largest distance, holds everything";
  for (const double radius : {0.0, s.distance(identity, quarter_turn_x), half_pi}) {
    const auto got = within(tree, identity, radius), want = within(oracle, identity, radius);
    EXPECT_TRUE(same_results(s, identity, got, want)) << "radius " << radius;
  }
  EXPECT_EQ(within(tree, identity, 0.0).size(), 2u) << "the identity and its negative";
  std::vector<cknn::neighbor<Eigen::Quaterniond, double>> out;
  tree.nearest(identity, 4, half_pi, out);
  ASSERT_EQ(out.size(), 4u);
  EXPECT_EQ(out[0].distance, 0);
  EXPECT_EQ(out[1].distance, 0);
}

TEST(se3_edges, radius_queries_include_keys_at_exactly_the_radius) {
  using pose = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;
  const cknn::se3<> s{1.0, 100.0};
  cknn::kd_tree<pose, cknn::se3<>> tree{s};
  cknn::linear<pose, cknn::se3<>> oracle{s};
  const Eigen::Vector3d o = Eigen::Vector3d::Zero(), x{3, 4, 0};
  std::vector<pose> edges{{o, identity},
                          {o, half_turn_x},
                          {o, quarter_turn_x},
                          {x, half_turn_x},
                          {x, Eigen::Quaterniond(-1, 0, 0, 0)}};
  // Far keys with almost the query's rotation: the rotation's share of the distance is below the
  // rounding of the position's, which a capped distance must not turn into a rejection.
  for (int i = 1; i <= 8; ++i) {
    const Eigen::Vector3d far{250.0 - 7 * i, -130.0 + 11 * i, 77.5 * i};
    edges.emplace_back(far, Eigen::Quaterniond(Eigen::AngleAxisd(
                                i * 2.1e-7, Eigen::Vector3d(1, i, 2).normalized())));
  }
  for (const pose& p : edges) tree.insert(p), oracle.insert(p);
  cknn_test::rng_t rng(13);
  for (int i = 0; i < 200; ++i) {
    const pose p{Eigen::Vector3d::Random() * 10, cknn_test::gen<cknn::so3<>>::uniform(rng)};
    tree.insert(p), oracle.insert(p);
  }
  const pose q{o, identity};
  for (const pose& p : edges) {
    const double radius = s.distance(q, p);  // exactly a key's distance: it must be included
    const auto got = within(tree, q, radius), want = within(oracle, q, radius);
    EXPECT_TRUE(same_results(s, q, got, want)) << "radius " << radius;
    bool found = false;
    for (const auto& n : got)
      found = found || (std::get<0>(n.value) == std::get<0>(p) && n.distance == radius);
    EXPECT_TRUE(found) << "the key at exactly radius " << radius;
  }
  EXPECT_EQ(s.distance(q, edges[3]), 5 + 100 * half_pi);
}

TEST(kd_tree_move, moves_values_and_leaves_an_empty_usable_tree) {
  using tree_t = cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>>;
  tree_t a;
  for (int i = 0; i < 1000; ++i) a.insert(Eigen::Vector3d::Random());
  tree_t b(std::move(a));
  EXPECT_EQ(b.size(), 1000u);
  EXPECT_EQ(a.size(),
            0u);  // NOLINT(bugprone-use-after-move): moved-from trees are empty and usable
  EXPECT_NO_THROW(cknn::verify(b));
  EXPECT_NO_THROW(cknn::verify(a));
  a.insert(Eigen::Vector3d::Zero());
  EXPECT_EQ(a.nearest(Eigen::Vector3d::Zero())->distance, 0);
  tree_t c;
  c.insert(Eigen::Vector3d::Ones());
  c = std::move(b);
  EXPECT_EQ(c.size(), 1000u);
  EXPECT_EQ(b.size(), 0u);  // NOLINT(bugprone-use-after-move)
  EXPECT_NO_THROW(cknn::verify(c));
  std::vector<tree_t> many;  // a vector of trees grows by moving them
  for (int i = 0; i < 5; ++i) many.emplace_back().insert(Eigen::Vector3d::Constant(i));
  for (int i = 0; i < 5; ++i)
    EXPECT_EQ(many[std::size_t(i)].nearest(Eigen::Vector3d::Zero())->value.x(), i);
}

template <class Tree, class K>
concept k_nearest_accepts = requires(const Tree& t, const typename Tree::key_type& q, K k,
                                     std::vector<typename Tree::neighbor_type>& out) {
  t.nearest(q, k, out);
};
template <class Tree, class K>
concept k_radius_accepts = requires(const Tree& t, const typename Tree::key_type& q, K k,
                                    std::vector<typename Tree::neighbor_type>& out) {
  t.nearest(q, k, 1.0, out);
};
using r3_tree = cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>>;
// nearest(q, 0.5, out) reads like a radius query; it must not compile as k = 0.
static_assert(!k_nearest_accepts<r3_tree, double> && !k_nearest_accepts<r3_tree, float>);
static_assert(!k_radius_accepts<r3_tree, double>);
static_assert(k_nearest_accepts<r3_tree, int> && k_nearest_accepts<r3_tree, std::size_t>);
static_assert(k_radius_accepts<r3_tree, unsigned>);
static_assert(std::is_move_constructible_v<r3_tree> && std::is_move_assignable_v<r3_tree>);
static_assert(!std::is_copy_constructible_v<r3_tree> && !std::is_copy_assignable_v<r3_tree>);

}  // namespace
