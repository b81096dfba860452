#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// kd_tree against brute force, for one policy at a time: every space (the library's and a user's,
// examples/joint_space.hpp) x query type, on uniform,
// clustered, duplicate-heavy, grid (on-split-plane), antipodal and volume-border data; invariants
// after every build; erase interleaved with inserts and queries. A typed-parameterised suite:
// kd_tree_<policy>_test.cpp instantiate it per policy, in one test executable.
#include "test_support.hpp"

#include <algorithm>
#include <string>

namespace cknn_test {

template <class Space, class Policy, std::size_t LeafSize = 8>
struct config {
  using space = Space;
  using policy = Policy;
  static constexpr std::size_t leaf_size = LeafSize;
};

/// Every space under Policy, then Extra configurations (other leaf sizes).
template <class Policy, class... Extra>
using configs = ::testing::Types<
    config<cknn::l1<3>, Policy>, config<cknn::l2<3>, Policy>, config<cknn::linf<3>, Policy>,
    config<cknn::lp<4, 3>, Policy>, config<cknn::l2<Eigen::Dynamic>, Policy>,
    config<cknn::l2<3, float>, Policy>, config<cknn::so2<>, Policy>, config<cknn::so3<>, Policy>,
    config<cknn::so3<float>, Policy>, config<cknn::se2<>, Policy>, config<cknn::se3<>, Policy>,
    config<cknn::se3<float>, Policy>,
    config<cknn::cartesian<cknn::l2<2>, cknn::so2<>, cknn::so3<>>, Policy>,
    config<cknn::cartesian<cknn::so3<>, cknn::l2<2>>, Policy>, config<arm::joint_space<3>, Policy>,
    config<cknn::lp_norm<3>, Policy>, config<cknn::lp_norm<Eigen::Dynamic>, Policy>,
    config<cknn::torus<3>, Policy>, config<cknn::torus<Eigen::Dynamic>, Policy>, Extra...>;

template <class C>
class kd_tree_vs_brute_force : public ::testing::Test {
 protected:
  using space = typename C::space;
  using key = typename space::key_type;
  using tree_t = cknn::kd_tree<key, space, std::identity, typename C::policy, C::leaf_size>;
  using oracle_t = cknn::linear<key, space, std::identity, cknn::single_thread>;
  using scalar = typename space::scalar;
  using result = std::vector<cknn::neighbor<key, scalar>>;

  /// Builds tree and oracle from n keys of the given shape and compares every query type on
  /// `queries` queries: half fresh keys, half stored keys (exact hits).
  void check(shape sh, std::size_t n, std::size_t queries, std::uint64_t seed) {
    SCOPED_TRACE(std::string("shape ") + name(sh) + ", seed " + std::to_string(seed));
    const space s = gen<space>::make();
    tree_t tree{s};
    oracle_t oracle{s};
    rng_t rng(seed);
    std::vector<key> keys;
    for (std::size_t i = 0; i < n; ++i) {
      keys.push_back(gen<space>::key(s, rng, sh));
      tree.insert(keys.back());
      oracle.insert(keys.back());
    }
    ASSERT_EQ(tree.size(), n);
    ASSERT_NO_THROW(cknn::verify(tree));
    result got, want;
    for (std::size_t i = 0; i < queries; ++i) {
      const key q = i % 2 ? keys[rng() % keys.size()] : gen<space>::key(s, rng, sh);
      const auto one = tree.nearest(q);
      const auto best = oracle.nearest(q);
      ASSERT_TRUE(one && best);
      ASSERT_EQ(one->distance, best->distance) << "query " << i;
      for (std::size_t k : {std::size_t{1}, std::size_t{5}, std::size_t{16}, n + 3}) {
        tree.nearest(q, k, got);
        oracle.nearest(q, k, want);
        ASSERT_TRUE(same_results(s, q, got, want)) << "k = " << k << ", query " << i;
      }
      // Radius at the 10th distance: ties at the border are included by both.
      oracle.nearest(q, 10, want);
      const scalar r = want.back().distance;
      tree.within(q, r, got);
      oracle.within(q, r, want);
      ASSERT_TRUE(same_results(s, q, got, want)) << "within r = " << r << ", query " << i;
      ASSERT_GE(got.size(), std::min<std::size_t>(10, n));
      tree.nearest(q, 4, r, got);
      oracle.nearest(q, 4, r, want);
      ASSERT_TRUE(same_results(s, q, got, want)) << "4 within r = " << r << ", query " << i;
      tree.within(q, 0, got);
      oracle.within(q, 0, want);
      ASSERT_TRUE(same_results(s, q, got, want)) << "within 0, query " << i;
    }
  }
};
TYPED_TEST_SUITE_P(kd_tree_vs_brute_force);

TYPED_TEST_P(kd_tree_vs_brute_force, every_query_matches_on_every_shape) {
  std::uint64_t seed = 1;
  for (shape sh : all_shapes) this->check(sh, 3000, 60, seed++);
}

TYPED_TEST_P(kd_tree_vs_brute_force, tiny_trees_match) {
  for (std::size_t n : {1, 2, 7, 8, 9, 17}) this->check(shape::uniform, n, 10, 100 + n);
}

TYPED_TEST_P(kd_tree_vs_brute_force, empty_tree_answers_nothing) {
  typename TestFixture::tree_t tree{gen<typename TestFixture::space>::make()};
  rng_t rng(5);
  const auto q = gen<typename TestFixture::space>::key(tree.space(), rng, shape::uniform);
  EXPECT_FALSE(tree.nearest(q));
  typename TestFixture::result out(3);
  tree.nearest(q, 4, out);
  EXPECT_TRUE(out.empty());
  tree.within(q, 1, out);
  EXPECT_TRUE(out.empty());
  EXPECT_TRUE(tree.empty());
}

TYPED_TEST_P(kd_tree_vs_brute_force, erase_interleaved_with_inserts_and_queries) {
  using key_t = typename TestFixture::key;
  const auto s = gen<typename TestFixture::space>::make();
  typename TestFixture::tree_t tree{s};
  std::vector<key_t> live;  // the oracle: the multiset of stored keys
  rng_t rng(77);
  typename TestFixture::result got, want;
  for (int step = 0; step < 4000; ++step) {
    const auto action = rng() % 10;
    if (action < 6 || live.empty()) {
      live.push_back(gen<typename TestFixture::space>::key(
          s, rng, step % 3 ? shape::uniform : shape::duplicates));
      tree.insert(live.back());
    } else if (action < 9) {
      const std::size_t i = rng() % live.size();
      ASSERT_TRUE(tree.erase(live[i])) << "step " << step;
      live[i] = live.back();
      live.pop_back();
    } else {
      typename TestFixture::oracle_t oracle{s};
      for (const key_t& k : live) oracle.insert(k);
      const key_t q = gen<typename TestFixture::space>::key(s, rng, shape::uniform);
      tree.nearest(q, 8, got);
      oracle.nearest(q, 8, want);
      ASSERT_TRUE(same_results(s, q, got, want)) << "step " << step;
    }
    ASSERT_EQ(tree.size(), live.size());
  }
  ASSERT_NO_THROW(cknn::verify(tree));
  std::size_t seen = 0;
  tree.for_each([&](const key_t&) { ++seen; });
  EXPECT_EQ(seen, live.size());
  // Erasing what is not there finds nothing and changes nothing.
  const key_t absent = gen<typename TestFixture::space>::key(s, rng, shape::uniform);
  EXPECT_FALSE(tree.erase(absent));
  EXPECT_EQ(tree.size(), live.size());
}

TYPED_TEST_P(kd_tree_vs_brute_force, clear_empties_and_tree_is_reusable) {
  const auto s = gen<typename TestFixture::space>::make();
  typename TestFixture::tree_t tree{s};
  rng_t rng(3);
  for (int i = 0; i < 500; ++i)
    tree.insert(gen<typename TestFixture::space>::key(s, rng, shape::uniform));
  tree.clear();
  EXPECT_TRUE(tree.empty());
  const auto k = gen<typename TestFixture::space>::key(s, rng, shape::uniform);
  EXPECT_FALSE(tree.nearest(k));
  tree.insert(k);
  ASSERT_TRUE(tree.nearest(k));
  EXPECT_EQ(tree.nearest(k)->distance, 0);
}

// Large k, where the result set gathers candidates in a buffer and selects (k above
// k_nearest's heap_limit), checked against a full sort of every stored distance rather than
// against linear, which shares the result set.
TYPED_TEST_P(kd_tree_vs_brute_force, large_k_matches_a_full_sort) {
  using space_t = typename TestFixture::space;
  using scalar_t = typename TestFixture::scalar;
  constexpr std::size_t heap_limit = cknn::detail::k_nearest<space_t, int>::heap_limit;
  const space_t s = gen<space_t>::make();
  rng_t rng(91);
  for (shape sh : {shape::uniform, shape::duplicates}) {
    SCOPED_TRACE(name(sh));
    const std::size_t n = 5 * heap_limit;
    typename TestFixture::tree_t tree{s};
    std::vector<typename TestFixture::key> keys;
    for (std::size_t i = 0; i < n; ++i)
      keys.push_back(gen<space_t>::key(s, rng, sh)), tree.insert(keys.back());
    typename TestFixture::result got;
    for (int query = 0; query < 6; ++query) {
      const auto q = gen<space_t>::key(s, rng, sh);
      std::vector<scalar_t> all;
      for (const auto& k : keys) all.push_back(stored_distance(s, q, k));
      std::sort(all.begin(), all.end());
      auto check_prefix = [&](std::size_t expect, scalar_t slack, const char* what) {
        ASSERT_EQ(got.size(), expect) << what;
        for (std::size_t i = 0; i < got.size(); ++i) {
          ASSERT_EQ(stored_distance(s, q, got[i].value), got[i].distance) << what << ", rank " << i;
          if (i > 0) {
            ASSERT_LE(got[i - 1].distance, got[i].distance) << what << ", rank " << i;
          }
          if (slack == 0) {
            ASSERT_EQ(got[i].distance, all[i]) << what << ", rank " << i;
          } else {
            ASSERT_LE(got[i].distance, (1 + slack) * all[i]) << what << ", rank " << i;
          }
        }
      };
      for (std::size_t k : {heap_limit + 1, 2 * heap_limit + 7, n - 1, n, n + 5}) {
        tree.nearest(q, k, got);
        check_prefix(std::min(k, n), 0, "k nearest");
      }
      // Within a radius that holds more than k values, and one that holds fewer.
      for (std::size_t at : {3 * heap_limit, heap_limit / 2}) {
        const scalar_t r = all[at];
        const auto inside =
            static_cast<std::size_t>(std::upper_bound(all.begin(), all.end(), r) - all.begin());
        tree.nearest(q, heap_limit + 3, r, got);
        check_prefix(std::min(heap_limit + 3, inside), 0, "k nearest within r");
      }
      tree.nearest(q, 2 * heap_limit, got, scalar_t(0.5));
      check_prefix(2 * heap_limit, scalar_t(0.5), "approximate k nearest");
    }
  }
}

REGISTER_TYPED_TEST_SUITE_P(kd_tree_vs_brute_force, every_query_matches_on_every_shape,
                            tiny_trees_match, empty_tree_answers_nothing,
                            erase_interleaved_with_inserts_and_queries,
                            clear_empties_and_tree_is_reusable, large_k_matches_a_full_sort);

}  // namespace cknn_test
