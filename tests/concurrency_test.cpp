// A first concurrency test: 8 threads on 2 cores insert and query one tree; afterwards it equals
// brute force and holds every inserted value exactly once. Also erase beside inserts and queries.
#include "test_support.hpp"

#include <algorithm>
#include <atomic>
#include <latch>
#include <thread>

namespace {

using namespace cknn_test;

struct item {
  std::uint32_t id;
  std::tuple<Eigen::Vector3d, Eigen::Quaterniond> key;
  bool operator==(const item& o) const { return id == o.id; }
};
struct key_of_item {
  const std::tuple<Eigen::Vector3d, Eigen::Quaterniond>& operator()(const item& i) const { return i.key; }
};

template <class Policy>
class concurrent_use : public ::testing::Test {};
using policies = ::testing::Types<cknn::concurrent, cknn::locked>;
TYPED_TEST_SUITE(concurrent_use, policies);

TYPED_TEST(concurrent_use, eight_threads_insert_and_query_then_tree_equals_brute_force) {
  constexpr int threads = 8;
  constexpr std::uint32_t per_thread = 5000;
  const cknn::se3<> s = paper_se3();
  cknn::kd_tree<item, cknn::se3<>, key_of_item, TypeParam> tree{s};
  std::vector<std::vector<item>> made(threads);
  std::atomic<std::size_t> wrong{0};
  std::latch start(threads);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      rng_t rng(static_cast<std::uint64_t>(t) + 1);
      std::vector<cknn::neighbor<item, double>> out;
      start.arrive_and_wait();
      for (std::uint32_t i = 0; i < per_thread; ++i) {
        const shape sh = i % 3 == 0 ? shape::duplicates : shape::uniform;
        const item it{static_cast<std::uint32_t>(t) * per_thread + i, gen<cknn::se3<>>::key(s, rng, sh)};
        tree.insert(it);
        made[static_cast<std::size_t>(t)].push_back(it);
        // My own insert has returned: I must find it at distance 0.
        tree.nearest(it.key, 4, out);
        if (out.empty() || out.front().distance != 0) wrong.fetch_add(1, std::memory_order_relaxed);
        // No phantoms: every result carries its true distance.
        for (const auto& n : out)
          if (stored_distance(s, it.key, n.value.key) != n.distance) wrong.fetch_add(1, std::memory_order_relaxed);
      }
    });
  }
  for (auto& th : pool) th.join();
  EXPECT_EQ(wrong.load(), 0u);
  ASSERT_EQ(tree.size(), std::size_t{threads} * per_thread);
  ASSERT_NO_THROW(tree.verify());
  std::vector<std::uint32_t> ids;
  tree.for_each([&](const item& it) { ids.push_back(it.id); });
  std::sort(ids.begin(), ids.end());
  ASSERT_EQ(ids.size(), std::size_t{threads} * per_thread);
  for (std::size_t i = 0; i < ids.size(); ++i) ASSERT_EQ(ids[i], i) << "lost or duplicated value";

  cknn::linear<item, cknn::se3<>, key_of_item, cknn::single_thread> oracle{s};
  for (const auto& v : made)
    for (const item& it : v) oracle.insert(it);
  rng_t rng(99);
  std::vector<cknn::neighbor<item, double>> got, want;
  for (int i = 0; i < 200; ++i) {
    const auto q = gen<cknn::se3<>>::key(s, rng, shape::uniform);
    tree.nearest(q, 16, got);
    oracle.nearest(q, 16, want);
    ASSERT_EQ(got.size(), want.size());
    for (std::size_t j = 0; j < got.size(); ++j) ASSERT_EQ(got[j].distance, want[j].distance);
  }
}

TEST(concurrent_erase, erasers_inserters_and_readers_agree_at_the_end) {
  constexpr int threads = 6;
  constexpr std::uint32_t per_thread = 4000;
  const cknn::l2<3> s;
  struct value {
    std::uint32_t id;
    Eigen::Vector3d p;
    bool operator==(const value& o) const { return id == o.id; }
  };
  struct key_of {
    const Eigen::Vector3d& operator()(const value& v) const { return v.p; }
  };
  cknn::kd_tree<value, cknn::l2<3>, key_of> tree{s};
  std::vector<std::vector<value>> kept(threads);
  std::atomic<std::size_t> wrong{0};
  std::latch start(threads);
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      rng_t rng(static_cast<std::uint64_t>(t) + 50);
      std::vector<cknn::neighbor<value, double>> out;
      start.arrive_and_wait();
      for (std::uint32_t i = 0; i < per_thread; ++i) {
        const value v{static_cast<std::uint32_t>(t) * per_thread + i, gen<cknn::l2<3>>::key(s, rng, shape::uniform)};
        tree.insert(v);
        if (i % 2) {  // erase every other value right away: once erased, never found again
          if (!tree.erase(v)) wrong.fetch_add(1, std::memory_order_relaxed);
          tree.within(v.p, 0, out);
          for (const auto& n : out)
            if (n.value.id == v.id) wrong.fetch_add(1, std::memory_order_relaxed);
        } else {
          kept[static_cast<std::size_t>(t)].push_back(v);
        }
      }
    });
  }
  for (auto& th : pool) th.join();
  EXPECT_EQ(wrong.load(), 0u);
  ASSERT_EQ(tree.size(), std::size_t{threads} * per_thread / 2);
  ASSERT_NO_THROW(tree.verify());
  std::vector<std::uint32_t> ids, want;
  tree.for_each([&](const value& v) { ids.push_back(v.id); });
  for (const auto& k : kept)
    for (const value& v : k) want.push_back(v.id);
  std::sort(ids.begin(), ids.end());
  std::sort(want.begin(), want.end());
  EXPECT_EQ(ids, want);
}

}  // namespace
