// SPDX-License-Identifier: BSD-3-Clause
// kd_tree properties beyond brute-force agreement (that is kd_tree_vs_brute_force.hpp, run per
// policy): values stored through KeyOf, logarithmic depth under identical and sorted keys,
// SE(3) keys with both quaternion signs, reuse of the output's capacity, and the lifetime of
// stored values through splits, erases, rebuilds, clear and throwing copies.
#include "test_support.hpp"

#include <algorithm>
#include <bit>
#include <tuple>

namespace {

using namespace cknn_test;

struct tagged {
  int id;
  Eigen::Vector3d p;
  bool operator==(const tagged& o) const { return id == o.id; }
};
struct key_of_tagged {
  const Eigen::Vector3d& operator()(const tagged& t) const { return t.p; }
};

TEST(kd_tree, stores_values_through_key_of) {
  cknn::kd_tree<tagged, cknn::l2<3>, key_of_tagged> tree;
  for (int i = 0; i < 100; ++i) tree.insert({i, Eigen::Vector3d(i, 0, 0)});
  const auto n = tree.nearest(Eigen::Vector3d(41.4, 0, 0));
  ASSERT_TRUE(n);
  EXPECT_EQ(n->value.id, 41);
  EXPECT_NEAR(n->distance, 0.4, 1e-12);
  EXPECT_TRUE(tree.erase({41, Eigen::Vector3d(41, 0, 0)}));
  EXPECT_EQ(tree.nearest(Eigen::Vector3d(41.4, 0, 0))->value.id, 42);
  // Same key, other value: not erased.
  EXPECT_FALSE(tree.erase({7, Eigen::Vector3d(8, 0, 0)}));
}

TEST(kd_tree, a_million_identical_keys_keep_depth_logarithmic) {
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>, std::identity, cknn::single_thread> tree;
  const Eigen::Vector3d p(1, 2, 3);
  for (int i = 0; i < 1'000'000; ++i) tree.insert(p);
  const cknn::tree_stats st = cknn::stats(tree);
  EXPECT_EQ(st.values, 1'000'000u);
  EXPECT_LE(st.depth, 40u) << "ties must spread over both children";
  std::vector<cknn::neighbor<Eigen::Vector3d, double>> out;
  tree.nearest(Eigen::Vector3d(1, 2, 4), 16, out);
  ASSERT_EQ(out.size(), 16u);
  EXPECT_EQ(out.back().distance, 1.0);
}

/// Keys inserted in sorted order (on a line, and sorted by one coordinate) make the tree rebuild
/// subtrees; depth stays logarithmic, the invariants hold and answers equal brute force.
template <class Policy>
void check_sorted(std::vector<Eigen::Vector3d> keys) {
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>, std::identity, Policy> tree;
  cknn::linear<Eigen::Vector3d, cknn::l2<3>, std::identity, cknn::single_thread> oracle;
  for (const auto& k : keys) tree.insert(k), oracle.insert(k);
  const cknn::tree_stats st = cknn::stats(tree);
  EXPECT_GT(st.rebuilds, 0u);
  EXPECT_LE(st.depth, 2 * std::size_t(std::bit_width(keys.size() / 8 + 1)) + 8);
  EXPECT_GE(st.mean_leaf_fill, 0.4) << "rebuilt leaves must not be mostly empty";
  ASSERT_NO_THROW(cknn::verify(tree));
  std::vector<cknn::neighbor<Eigen::Vector3d, double>> got, want;
  rng_t rng(8);
  for (int i = 0; i < 100; ++i) {
    const Eigen::Vector3d q = i % 2 ? keys[rng() % keys.size()]
                                    : gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::uniform);
    tree.nearest(q, 10, got);
    oracle.nearest(q, 10, want);
    ASSERT_TRUE(same_results(cknn::l2<3>{}, q, got, want)) << "query " << i;
  }
}

TEST(kd_tree, sorted_keys_on_a_line_keep_depth_logarithmic) {
  std::vector<Eigen::Vector3d> keys;
  for (int i = 0; i < 100'000; ++i) keys.emplace_back(i * 1e-3, 2e-3 * i, -1e-3 * i);
  check_sorted<cknn::concurrent>(keys);
  check_sorted<cknn::single_thread>(keys);
  std::reverse(keys.begin(), keys.end());
  check_sorted<cknn::locked>(keys);
}

TEST(kd_tree, keys_sorted_by_one_coordinate_keep_depth_logarithmic) {
  rng_t rng(9);
  std::vector<Eigen::Vector3d> keys;
  for (int i = 0; i < 100'000; ++i)
    keys.push_back(gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::uniform));
  std::sort(keys.begin(), keys.end(), [](const auto& a, const auto& b) { return a.x() < b.x(); });
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
  for (const auto& k : keys) tree.insert(k);
  EXPECT_LE(cknn::stats(tree).depth, 2 * std::size_t(std::bit_width(keys.size() / 8 + 1)) + 8);
  ASSERT_NO_THROW(cknn::verify(tree));
}

TEST(kd_tree, identical_se3_keys_with_both_quaternion_signs) {
  cknn::kd_tree<std::tuple<Eigen::Vector3d, Eigen::Quaterniond>, cknn::se3<>> tree{paper_se3()};
  const Eigen::Quaterniond q = Eigen::Quaterniond(0.3, -0.5, 0.1, 0.8).normalized();
  Eigen::Quaterniond nq = q;
  nq.coeffs() = -q.coeffs();
  for (int i = 0; i < 100'000; ++i) tree.insert({Eigen::Vector3d(5, 5, 5), i % 2 ? q : nq});
  EXPECT_LE(cknn::stats(tree).depth, 36u);
  ASSERT_NO_THROW(cknn::verify(tree));
  std::vector<cknn::neighbor<std::tuple<Eigen::Vector3d, Eigen::Quaterniond>, double>> out;
  tree.nearest({Eigen::Vector3d(5, 5, 5), q}, 10, out);
  ASSERT_EQ(out.size(), 10u);
  for (const auto& n : out) EXPECT_EQ(n.distance, 0.0);
}

TEST(kd_tree, results_reuse_the_output_capacity) {
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
  rng_t rng(1);
  for (int i = 0; i < 1000; ++i)
    tree.insert(gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::uniform));
  std::vector<cknn::neighbor<Eigen::Vector3d, double>> out;
  out.reserve(64);
  const auto* data = out.data();
  tree.nearest(Eigen::Vector3d::Zero(), 16, out);
  tree.within(Eigen::Vector3d::Zero(), 0.2, out);
  EXPECT_EQ(out.data(), data);
  EXPECT_LE(out.size(), 64u);
}

/// A value that counts its live copies and can be told to throw on copy.
struct counted {
  static inline int live = 0;
  static inline int copies_until_throw = -1;  // < 0: never
  int id;
  Eigen::Vector3d p;
  counted(int i, Eigen::Vector3d q) : id(i), p(q) { ++live; }
  counted(const counted& o) : id(o.id), p(o.p) {
    if (copies_until_throw == 0) throw std::runtime_error("copy refused");
    if (copies_until_throw > 0) --copies_until_throw;
    ++live;
  }
  counted& operator=(const counted&) = default;
  ~counted() { --live; }
  bool operator==(const counted& o) const { return id == o.id; }
};
struct key_of_counted {
  const Eigen::Vector3d& operator()(const counted& c) const { return c.p; }
};

template <class Policy>
class value_lifetime : public ::testing::Test {};
using lifetime_policies = ::testing::Types<cknn::concurrent, cknn::locked, cknn::single_thread>;
TYPED_TEST_SUITE(value_lifetime, lifetime_policies);

TYPED_TEST(value_lifetime, every_copy_is_destroyed_through_splits_erases_rebuilds_and_clear) {
  ASSERT_EQ(counted::live, 0);
  {
    cknn::kd_tree<counted, cknn::l2<3>, key_of_counted, TypeParam> tree;
    for (int i = 0; i < 20'000; ++i)
      tree.insert(counted{i, Eigen::Vector3d(i, 0, 0)});  // sorted: rebuilds
    for (int i = 0; i < 20'000; i += 3)
      ASSERT_TRUE(tree.erase(counted{i, Eigen::Vector3d(i, 0, 0)}));
    for (int i = 0; i < 5'000; ++i) tree.insert(counted{-i - 1, Eigen::Vector3d(0.5 + i, 1, 0)});
    EXPECT_GT(cknn::stats(tree).rebuilds, 0u);
    ASSERT_NO_THROW(cknn::verify(tree));
    tree.clear();
    EXPECT_TRUE(tree.empty());
    for (int i = 0; i < 1'000; ++i) tree.insert(counted{i, Eigen::Vector3d(0, i, 0)});
  }
  EXPECT_EQ(counted::live, 0) << "values leaked or destroyed twice";
}

TYPED_TEST(value_lifetime, a_throwing_copy_leaves_the_tree_intact) {
  {
    cknn::kd_tree<counted, cknn::l2<3>, key_of_counted, TypeParam> tree;
    rng_t rng(4);
    int next = 0, thrown = 0;
    for (int round = 0; round < 400; ++round) {
      const std::size_t before = tree.size();
      counted::copies_until_throw = static_cast<int>(rng() % 12);  // the throw lands in an append,
      try {                                                        // a split or a compaction
        for (int i = 0; i < 12; ++i)
          tree.insert(counted{next++, gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::uniform)});
      } catch (const std::runtime_error&) {
        ++thrown;
      }
      counted::copies_until_throw = -1;
      EXPECT_GE(tree.size(), before);
      if (round % 40 == 0) {
        ASSERT_NO_THROW(cknn::verify(tree));
      }
    }
    EXPECT_GT(thrown, 0);
    ASSERT_NO_THROW(cknn::verify(tree));
    std::size_t seen = 0;
    tree.for_each([&](const counted&) { ++seen; });
    EXPECT_EQ(seen, tree.size());
  }
  EXPECT_EQ(counted::live, 0);
}

}  // namespace
