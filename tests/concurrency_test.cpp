// SPDX-License-Identifier: BSD-3-Clause
// Concurrency tests under the concurrent and locked policies: 8 threads on 2 cores insert and
// query one tree, and afterwards it equals brute force and holds every inserted value exactly once;
// for_each beside inserts; erase beside inserts and queries, and erase racing the rebuilds that
// sorted inserts trigger.
#include "test_support.hpp"

#include <algorithm>
#include <atomic>
#include <chrono>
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
  const std::tuple<Eigen::Vector3d, Eigen::Quaterniond>& operator()(const item& i) const {
    return i.key;
  }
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
        const item it{static_cast<std::uint32_t>(t) * per_thread + i,
                      gen<cknn::se3<>>::key(s, rng, sh)};
        tree.insert(it);
        made[static_cast<std::size_t>(t)].push_back(it);
        // My own insert has returned: I must find it, by its id (other threads store the same
        // duplicate keys, so a value at distance 0 alone proves nothing).
        tree.within(it.key, 0, out);
        if (std::none_of(out.begin(), out.end(),
                         [&](const auto& n) { return n.value.id == it.id; }))
          wrong.fetch_add(1, std::memory_order_relaxed);
        // No phantoms: every result carries its true distance.
        tree.nearest(it.key, 4, out);
        for (const auto& n : out)
          if (stored_distance(s, it.key, n.value.key) != n.distance)
            wrong.fetch_add(1, std::memory_order_relaxed);
      }
    });
  }
  for (auto& th : pool) th.join();
  EXPECT_EQ(wrong.load(), 0u);
  ASSERT_EQ(tree.size(), std::size_t{threads} * per_thread);
  ASSERT_NO_THROW(cknn::verify(tree));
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

TYPED_TEST(concurrent_use, for_each_beside_inserts_visits_every_earlier_value_once) {
  // Writers insert while readers call for_each. Each for_each must visit every value whose insert
  // completed before it began (learned through release/acquire counters) exactly once, and any
  // other value at most once; nothing it visits may be a value whose insert had not begun.
  constexpr std::uint32_t writers = 3, readers = 3, initial = 5000, per_writer = 10000,
                          calls_per_reader = 40;
  constexpr std::uint32_t total = initial + writers * per_writer;
  const cknn::se3<> s = paper_se3();
  cknn::kd_tree<item, cknn::se3<>, key_of_item, TypeParam> tree{s};
  rng_t keys_rng(11);
  std::vector<item> items;
  for (std::uint32_t id = 0; id < total; ++id)
    items.push_back(
        {id, gen<cknn::se3<>>::key(s, keys_rng, id % 5 ? shape::uniform : shape::duplicates)});
  for (std::uint32_t id = 0; id < initial; ++id) tree.insert(items[id]);
  // Writer w inserts ids initial + w * per_writer + [0, per_writer): started / done count them.
  std::vector<std::atomic<std::uint32_t>> started(writers), done(writers);
  std::atomic<std::uint32_t> writing{writers};
  std::atomic<std::size_t> wrong{0}, concurrent_calls{0};
  std::latch start(writers + readers);
  std::vector<std::thread> pool;
  for (std::uint32_t w = 0; w < writers; ++w)
    pool.emplace_back([&, w] {
      start.arrive_and_wait();
      for (std::uint32_t i = 0; i < per_writer; ++i) {
        // relaxed: a for_each that visits the value reads `started` after it (see below).
        started[w].store(i + 1, std::memory_order_relaxed);
        tree.insert(items[initial + w * per_writer + i]);
        done[w].store(i + 1, std::memory_order_release);  // the insert happens before an acquirer
      }
      writing.fetch_sub(1, std::memory_order_release);
    });
  for (std::uint32_t r = 0; r < readers; ++r)
    pool.emplace_back([&] {
      std::vector<std::uint32_t> seen(total), before(writers), after(writers);
      start.arrive_and_wait();
      // A fixed number of calls, with a pause between them: under locked, readers back to back
      // would starve the writers (std::shared_mutex may prefer readers).
      for (std::uint32_t call = 0; call < calls_per_reader; ++call) {
        std::this_thread::sleep_for(std::chrono::microseconds(200));
        const bool overlapping = writing.load(std::memory_order_acquire) > 0;
        for (std::uint32_t w = 0; w < writers; ++w)
          before[w] = done[w].load(std::memory_order_acquire);
        std::fill(seen.begin(), seen.end(), 0u);
        tree.for_each([&](const item& it) { ++seen[it.id]; });
        for (std::uint32_t w = 0; w < writers; ++w)
          after[w] = started[w].load(std::memory_order_relaxed);
        if (overlapping && writing.load(std::memory_order_acquire) > 0)
          concurrent_calls.fetch_add(1, std::memory_order_relaxed);
        for (std::uint32_t id = 0; id < total; ++id) {
          const bool earlier =
              id < initial || (id - initial) % per_writer < before[(id - initial) / per_writer];
          const bool begun =
              id < initial || (id - initial) % per_writer < after[(id - initial) / per_writer];
          if (earlier ? seen[id] != 1 : seen[id] > (begun ? 1u : 0u))
            wrong.fetch_add(1, std::memory_order_relaxed);
        }
      }
    });
  for (auto& th : pool) th.join();
  EXPECT_EQ(wrong.load(), 0u) << "for_each visits that broke the contract";
  EXPECT_GT(concurrent_calls.load(), 0u) << "no for_each call overlapped the inserts";
  std::vector<std::uint32_t> ids;
  tree.for_each([&](const item& it) { ids.push_back(it.id); });
  std::sort(ids.begin(), ids.end());
  ASSERT_EQ(ids.size(), std::size_t{total});
  for (std::uint32_t i = 0; i < total; ++i) ASSERT_EQ(ids[i], i) << "lost or duplicated value";
}

struct value {
  std::uint32_t id;
  Eigen::Vector3d p;
  bool operator==(const value& o) const { return id == o.id; }
};
struct key_of_value {
  const Eigen::Vector3d& operator()(const value& v) const { return v.p; }
};

template <class Policy>
class concurrent_erase : public ::testing::Test {};
TYPED_TEST_SUITE(concurrent_erase, policies);

TYPED_TEST(concurrent_erase, erasers_inserters_and_readers_agree_at_the_end) {
  constexpr int threads = 6;
  constexpr std::uint32_t per_thread = 4000;
  const cknn::l2<3> s;
  cknn::kd_tree<value, cknn::l2<3>, key_of_value, TypeParam> tree{s};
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
        const value v{static_cast<std::uint32_t>(t) * per_thread + i,
                      gen<cknn::l2<3>>::key(s, rng, shape::uniform)};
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
  ASSERT_NO_THROW(cknn::verify(tree));
  std::vector<std::uint32_t> ids, want;
  tree.for_each([&](const value& v) { ids.push_back(v.id); });
  for (const auto& k : kept)
    for (const value& v : k) want.push_back(v.id);
  std::sort(ids.begin(), ids.end());
  std::sort(want.begin(), want.end());
  EXPECT_EQ(ids, want);
}

TYPED_TEST(concurrent_erase, erases_racing_rebuilds_leave_exactly_the_survivors) {
  // Two inserters store keys on a line in increasing order, which makes the tree rebuild the
  // subtree at the frontier again and again; two erasers chase the frontier and erase half of the
  // values right after their inserts complete, so erases meet leaves that a rebuild holds or has
  // just replaced (the erase then descends again).
  constexpr std::uint32_t inserters = 2, erasers = 2, per_inserter = 30000;
  constexpr std::uint32_t total = inserters * per_inserter;
  cknn::kd_tree<value, cknn::l2<3>, key_of_value, TypeParam> tree;
  auto make = [](std::uint32_t id) {  // inserter t's i-th value is id i * inserters + t
    const double x = double(id) / double(total);
    return value{id, Eigen::Vector3d(x, 2 * x, -x)};
  };
  std::vector<std::atomic<std::uint32_t>> done(inserters);  // per inserter: inserts completed
  std::atomic<std::size_t> failed_erases{0};
  std::latch start(inserters + erasers);
  std::vector<std::thread> pool;
  for (std::uint32_t t = 0; t < inserters; ++t)
    pool.emplace_back([&, t] {
      start.arrive_and_wait();
      for (std::uint32_t i = 0; i < per_inserter; ++i) {
        tree.insert(make(i * inserters + t));
        done[t].store(i + 1, std::memory_order_release);  // the insert happens before an acquirer
      }
    });
  // Eraser e erases the values of inserter e whose index i is even, each once it is inserted.
  for (std::uint32_t e = 0; e < erasers; ++e)
    pool.emplace_back([&, e] {
      start.arrive_and_wait();
      for (std::uint32_t i = 0; i < per_inserter; i += 2) {
        while (done[e % inserters].load(std::memory_order_acquire) <= i) std::this_thread::yield();
        if (!tree.erase(make(i * inserters + e % inserters)))
          failed_erases.fetch_add(1, std::memory_order_relaxed);
      }
    });
  for (auto& th : pool) th.join();
  EXPECT_EQ(failed_erases.load(), 0u) << "erases of inserted values that found nothing";
  EXPECT_GT(cknn::stats(tree).rebuilds, 0u) << "sorted inserts must have rebuilt subtrees";
  ASSERT_NO_THROW(cknn::verify(tree));
  std::vector<std::uint32_t> ids, want;
  tree.for_each([&](const value& v) { ids.push_back(v.id); });
  std::sort(ids.begin(), ids.end());
  for (std::uint32_t id = 0; id < total; ++id)
    if ((id / inserters) % 2 == 1) want.push_back(id);  // odd indices survive
  EXPECT_EQ(tree.size(), want.size());
  EXPECT_TRUE(ids == want) << ids.size() << " values survive, " << want.size() << " should";
}

}  // namespace
