// SPDX-License-Identifier: BSD-3-Clause
// Bulk insert: a balanced build into an empty tree (1 and 2 threads), per-value inserts into a
// non-empty one, both equal to brute force and verified; bad keys change nothing; a bulk insert
// racing per-value inserts into an empty tree loses no value.
#include "test_support.hpp"

#include <latch>
#include <list>
#include <thread>

namespace {

using namespace cknn_test;

template <class Space, class Policy = cknn::concurrent>
struct config {
  using space = Space;
  using policy = Policy;
};
using configs =
    ::testing::Types<config<cknn::l2<3>>, config<cknn::l1<3>>, config<cknn::l2<Eigen::Dynamic>>,
                     config<cknn::so2<>>, config<cknn::so3<>>, config<cknn::se2<>>,
                     config<cknn::se3<>>, config<cknn::se3<>, cknn::locked>,
                     config<cknn::l2<3>, cknn::single_thread>>;

template <class C>
class bulk_insert : public ::testing::Test {
 protected:
  using space = typename C::space;
  using key = typename space::key_type;
  using tree_t = cknn::kd_tree<key, space, std::identity, typename C::policy, 8>;
  using oracle_t = cknn::linear<key, space, std::identity, cknn::single_thread>;

  void compare(const tree_t& tree, const oracle_t& oracle, const space& s, rng_t& rng, shape sh) {
    ASSERT_EQ(tree.size(), oracle.size());
    ASSERT_NO_THROW(cknn::verify(tree));
    std::vector<cknn::neighbor<key, typename space::scalar>> got, want;
    for (int i = 0; i < 60; ++i) {
      const key q = gen<space>::key(s, rng, sh);
      tree.nearest(q, 7, got);
      oracle.nearest(q, 7, want);
      ASSERT_TRUE(same_results(s, q, got, want)) << "query " << i;
    }
  }
};
TYPED_TEST_SUITE(bulk_insert, configs);

TYPED_TEST(bulk_insert, build_into_empty_tree_equals_brute_force_and_is_balanced) {
  using T = TestFixture;
  for (shape sh : {shape::uniform, shape::clustered, shape::duplicates, shape::grid}) {
    for (std::size_t threads : {1, 2}) {
      SCOPED_TRACE(std::string(name(sh)) + ", threads " + std::to_string(threads));
      const auto s = gen<typename T::space>::make();
      rng_t rng(7 + threads);
      std::vector<typename T::key> keys(40000);
      for (auto& k : keys) k = gen<typename T::space>::key(s, rng, sh);
      typename T::tree_t tree{s};
      typename T::oracle_t oracle{s};
      tree.insert(keys, threads);
      for (const auto& k : keys) oracle.insert(k);
      this->compare(tree, oracle, s, rng, sh);
      // full leaves and median splits: depth near log2(n / 8), far below the one-by-one bound
      EXPECT_LE(cknn::stats(tree).depth, 2 + std::bit_width(keys.size() / 8) + 4);
    }
  }
}

TYPED_TEST(bulk_insert, into_non_empty_tree_inserts_every_value) {
  using T = TestFixture;
  const auto s = gen<typename T::space>::make();
  rng_t rng(11);
  typename T::tree_t tree{s};
  typename T::oracle_t oracle{s};
  for (int i = 0; i < 100; ++i) {
    const auto k = gen<typename T::space>::key(s, rng, shape::uniform);
    tree.insert(k), oracle.insert(k);
  }
  std::list<typename T::key> more;  // not contiguous: the values are copied first
  for (int i = 0; i < 20000; ++i)
    more.push_back(gen<typename T::space>::key(s, rng, shape::clustered));
  tree.insert(more, 2);
  for (const auto& k : more) oracle.insert(k);
  this->compare(tree, oracle, s, rng, shape::clustered);
}

TEST(bulk_insert_checks, invalid_key_anywhere_leaves_tree_unchanged) {
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
  std::vector<Eigen::Vector3d> keys(10000, Eigen::Vector3d(1, 2, 3));
  keys[9000].y() = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(tree.insert(keys, 2), std::invalid_argument);
  EXPECT_EQ(tree.size(), 0u);
  EXPECT_FALSE(tree.nearest(Eigen::Vector3d::Zero()));
  tree.insert(Eigen::Vector3d(0, 0, 0));
  EXPECT_THROW(tree.insert(keys, 1), std::invalid_argument);
  EXPECT_EQ(tree.size(), 1u);
  keys[9000].y() = 2;
  tree.insert(keys);
  EXPECT_EQ(tree.size(), 10001u);
  EXPECT_NO_THROW(cknn::verify(tree));
}

TEST(bulk_insert_checks, racing_single_inserts_into_empty_tree_lose_nothing) {
  using key = Eigen::Vector3d;
  for (int round = 0; round < 20; ++round) {
    cknn::kd_tree<key, cknn::l2<3>> tree;
    rng_t rng(100 + static_cast<std::uint64_t>(round));
    std::vector<key> bulk(5000), single(300);
    for (auto& k : bulk) k = gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::uniform);
    for (auto& k : single) k = gen<cknn::l2<3>>::key(cknn::l2<3>{}, rng, shape::uniform);
    std::latch start(2);
    std::thread other([&] {
      start.arrive_and_wait();
      for (const auto& k : single) tree.insert(k);
    });
    start.arrive_and_wait();
    tree.insert(bulk, 2);
    other.join();
    ASSERT_EQ(tree.size(), bulk.size() + single.size()) << "round " << round;
    ASSERT_NO_THROW(cknn::verify(tree));
    cknn::linear<key, cknn::l2<3>, std::identity, cknn::single_thread> oracle;
    for (const auto& k : bulk) oracle.insert(k);
    for (const auto& k : single) oracle.insert(k);
    std::vector<cknn::neighbor<key, double>> got, want;
    for (const auto& q : single) {
      tree.nearest(q, 3, got), oracle.nearest(q, 3, want);
      ASSERT_TRUE(same_results(cknn::l2<3>{}, q, got, want));
      ASSERT_EQ(got.front().distance, 0.0);
    }
  }
}

}  // namespace
