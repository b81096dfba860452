// SPDX-License-Identifier: BSD-3-Clause
// Churn: long runs of erases and inserts (and erase_if) must leave a tree that answers exactly,
// holds exactly the live values, and stays as small and shallow as a tree built from them.
//   churn_stress.*: threads erasing, inserting, querying and calling erase_if on one tree, then an
//     exact multiset check and verify();
//   churn_differential.*: long random mixed sequences against cknn::linear (seed printed on
//     failure; CKNN_CHURN_SEED replays one);
//   churn_bounds.*: bytes and depth after 20 windows of sliding-window and random churn.
#include "test_support.hpp"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <deque>
#include <latch>
#include <thread>
#include <unordered_set>

namespace {

using namespace cknn_test;

using vec3 = Eigen::Vector3d;
struct item {
  std::uint32_t id;
  vec3 key;
  bool operator==(const item& o) const { return id == o.id; }
};
struct key_of_item {
  const vec3& operator()(const item& i) const { return i.key; }
};
template <class Policy = cknn::concurrent>
using tree3 = cknn::kd_tree<item, cknn::l2<3>, key_of_item, Policy>;

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}
std::uint64_t seed_or_random() {
  if (const char* v = std::getenv("CKNN_CHURN_SEED")) return std::strtoull(v, nullptr, 10);
  return std::random_device{}();
}

vec3 uniform_key(rng_t& rng) {
  std::uniform_real_distribution<double> u(-1, 1);
  return {u(rng), u(rng), u(rng)};
}

// ---- stress -------------------------------------------------------------------------------------

TEST(churn_stress, erase_insert_query_and_erase_if_keep_exactly_the_live_values) {
  const double scale = env_or("CKNN_STRESS_SCALE", 1);
  const auto steps = static_cast<std::uint32_t>(60000 * scale) + 2000;
  constexpr std::uint32_t window = 3000;
  constexpr int churners = 2;
  constexpr std::uint32_t stride = 1u << 24;  // churner t issues ids t * stride + i
  auto doomed = [](const item& v) { return v.id % 7 == 0; };  // what erase_if removes
  tree3<> tree;
  std::atomic<bool> done{false};
  std::atomic<std::size_t> wrong{0}, removed_by_erase_if{0};
  std::array<std::atomic<std::uint32_t>, churners> issued{};  // ids below are inserted (release)
  std::vector<std::deque<item>> live(churners);
  std::array<std::size_t, churners> doomed_inserted{}, doomed_erased{};
  std::latch start(churners + 2);
  std::vector<std::thread> pool;
  for (int t = 0; t < churners; ++t)
    pool.emplace_back([&, t] {
      rng_t rng(static_cast<std::uint64_t>(t) + 11);
      std::vector<cknn::neighbor<item, double>> out;
      auto& mine = live[static_cast<std::size_t>(t)];
      start.arrive_and_wait();
      for (std::uint32_t i = 0; i < steps; ++i) {
        // Thread 0 is a sliding window along x, thread 1 random churn.
        vec3 k = uniform_key(rng);
        if (t == 0) k.x() = -1 + 2.0 * double(i % 20000) / 20000.0;
        const item v{static_cast<std::uint32_t>(t) * stride + i, k};
        tree.insert(v);
        issued[static_cast<std::size_t>(t)].store(i + 1, std::memory_order_release);
        mine.push_back(v);
        if (doomed(v)) ++doomed_inserted[static_cast<std::size_t>(t)];
        tree.nearest(v.key, 1, out);  // my own insert has returned: found at distance 0
        if (!doomed(v) && (out.empty() || out.front().distance != 0)) wrong.fetch_add(1);
        if (mine.size() <= window) continue;
        std::size_t at = t == 0 ? 0 : std::uniform_int_distribution<std::size_t>(0, mine.size() - 1)(rng);
        const item gone = mine[at];
        mine.erase(mine.begin() + static_cast<std::ptrdiff_t>(at));
        const bool erased = tree.erase(gone);
        if (doomed(gone)) doomed_erased[static_cast<std::size_t>(t)] += erased ? 1 : 0;
        else if (!erased) wrong.fetch_add(1);  // only erase_if may have taken it first
        if (erased && tree.erase(gone)) wrong.fetch_add(1);  // exactly one copy was stored
      }
    });
  pool.emplace_back([&] {  // queries: exact distances, no phantoms
    rng_t rng(99);
    std::vector<cknn::neighbor<item, double>> out;
    start.arrive_and_wait();
    while (!done.load(std::memory_order_relaxed)) {
      const vec3 q = uniform_key(rng);
      tree.nearest(q, 16, out);
      for (std::size_t j = 0; j < out.size(); ++j) {
        const item& v = out[j].value;
        const std::uint32_t t = v.id / stride, i = v.id % stride;
        if (t >= churners || i >= issued[t].load(std::memory_order_acquire) + 64) wrong.fetch_add(1);
        if (out[j].distance != (v.key - q).norm() || (j && out[j].distance < out[j - 1].distance))
          wrong.fetch_add(1);
      }
    }
  });
  pool.emplace_back([&] {  // erase_if every few milliseconds
    start.arrive_and_wait();
    while (!done.load(std::memory_order_relaxed)) {
      removed_by_erase_if.fetch_add(tree.erase_if(doomed));
      std::this_thread::sleep_for(std::chrono::milliseconds(3));
    }
  });
  for (int t = 0; t < churners; ++t) pool[static_cast<std::size_t>(t)].join();
  done.store(true);
  for (std::size_t t = churners; t < pool.size(); ++t) pool[t].join();
  removed_by_erase_if.fetch_add(tree.erase_if(doomed));  // nothing doomed may remain

  EXPECT_EQ(wrong.load(), 0u);
  std::size_t inserted = 0, erased = 0;
  for (std::size_t t = 0; t < churners; ++t) inserted += doomed_inserted[t], erased += doomed_erased[t];
  // Every doomed value left exactly once, by erase or by erase_if.
  EXPECT_EQ(inserted, erased + removed_by_erase_if.load());
  std::vector<std::uint32_t> expected, got;
  for (const auto& mine : live)
    for (const item& v : mine)
      if (!doomed(v)) expected.push_back(v.id);
  tree.for_each([&](const item& v) { got.push_back(v.id); });
  std::sort(expected.begin(), expected.end());
  std::sort(got.begin(), got.end());
  EXPECT_EQ(got, expected);
  EXPECT_EQ(tree.size(), expected.size());
  ASSERT_NO_THROW(tree.verify());
  const cknn::tree_stats s = tree.stats();
  EXPECT_LE(s.depth, 2 * std::bit_width(expected.size() / tree3<>::leaf_size + 1) + 7) << "depth " << s.depth;
}

// ---- differential -------------------------------------------------------------------------------

template <class Policy>
class churn_differential : public ::testing::Test {};
using policies = ::testing::Types<cknn::concurrent, cknn::locked, cknn::single_thread>;
TYPED_TEST_SUITE(churn_differential, policies);

TYPED_TEST(churn_differential, long_mixed_sequences_answer_as_linear_does) {
  const std::uint64_t seed = seed_or_random();
  SCOPED_TRACE("seed " + std::to_string(seed) + " (set CKNN_CHURN_SEED to replay)");
  rng_t rng(seed);
  tree3<TypeParam> tree;
  std::vector<item> live;  // the model
  std::uint32_t next_id = 0;
  std::uniform_real_distribution<double> coin(0, 1);
  const auto ops = static_cast<std::size_t>(120000 * env_or("CKNN_STRESS_SCALE", 1)) + 5000;
  double drift = -1;  // the window's front along x
  std::vector<cknn::neighbor<item, double>> got, want;
  for (std::size_t op = 0; op < ops; ++op) {
    // Phases of growth, sliding window and shrinking, so the live count rises and falls.
    const double phase = double(op % 40000) / 40000;
    const double p_insert = phase < 0.3 ? 0.8 : phase < 0.7 ? 0.5 : 0.25;
    const double r = coin(rng);
    if (r < p_insert || live.empty()) {
      vec3 k = uniform_key(rng);
      if (coin(rng) < 0.5) k.x() = drift, drift = drift < 1 ? drift + 1e-4 : -1;  // advancing front
      if (coin(rng) < 0.05 && !live.empty()) k = live[rng() % live.size()].key;  // a duplicate key
      const item v{next_id++, k};
      tree.insert(v);
      live.push_back(v);
    } else if (r < 0.995) {
      // Erase the oldest (window) or a random live value; now and then a value never inserted.
      if (coin(rng) < 0.03) {
        ASSERT_FALSE(tree.erase(item{next_id + 1000000, uniform_key(rng)})) << "op " << op;
        continue;
      }
      const std::size_t at = coin(rng) < 0.5 ? 0 : rng() % live.size();
      ASSERT_TRUE(tree.erase(live[at])) << "op " << op;
      live.erase(live.begin() + static_cast<std::ptrdiff_t>(at));
    } else {
      const std::uint32_t mod = 3 + static_cast<std::uint32_t>(rng() % 20), rem = static_cast<std::uint32_t>(rng() % mod);
      auto pred = [&](const item& v) { return v.id % mod == rem; };
      const auto before = live.size();
      live.erase(std::remove_if(live.begin(), live.end(), pred), live.end());
      ASSERT_EQ(tree.erase_if(pred), before - live.size()) << "op " << op;
    }
    ASSERT_EQ(tree.size(), live.size()) << "op " << op;
    if (op % 97 != 0) continue;
    cknn::linear<item, cknn::l2<3>, key_of_item, cknn::single_thread> oracle;
    for (const item& v : live) oracle.insert(v);
    std::unordered_set<std::uint32_t> ids;
    for (const item& v : live) ids.insert(v.id);
    for (int q = 0; q < 4; ++q) {
      const vec3 key = q == 0 && !live.empty() ? live[rng() % live.size()].key : uniform_key(rng);
      const std::size_t k = 1 + rng() % 16;
      tree.nearest(key, k, got);
      oracle.nearest(key, k, want);
      ASSERT_EQ(got.size(), want.size()) << "op " << op;
      for (std::size_t j = 0; j < got.size(); ++j) {
        ASSERT_EQ(got[j].distance, want[j].distance) << "op " << op << " rank " << j;
        ASSERT_TRUE(ids.count(got[j].value.id)) << "op " << op << ": an erased value was returned";
      }
      tree.within(key, 0.2, got);
      oracle.within(key, 0.2, want);
      ASSERT_EQ(got.size(), want.size()) << "op " << op;
    }
    if (op % (97 * 50) == 0) {
      ASSERT_NO_THROW(tree.verify()) << "op " << op;
    }
  }
  ASSERT_NO_THROW(tree.verify());
}

// ---- bounds -------------------------------------------------------------------------------------

/// A tree built by inserting the live values in random order: what churn is compared with.
tree3<> fresh_copy(std::vector<item> values, rng_t& rng) {
  std::shuffle(values.begin(), values.end(), rng);
  tree3<> fresh;
  for (const item& v : values) fresh.insert(v);
  return fresh;
}

void expect_within_bounds(const tree3<>& churned, const std::vector<item>& live, rng_t& rng, const char* what) {
  const tree3<> fresh = fresh_copy({live.begin(), live.end()}, rng);
  const cknn::tree_stats c = churned.stats(), f = fresh.stats();
  EXPECT_EQ(c.values, live.size()) << what;
  // Without tightening these churns ended at 2.8x to 3.4x the bytes of a fresh tree.
  EXPECT_LE(double(c.bytes), 1.25 * double(f.bytes))
      << what << ": " << c.bytes << " bytes in " << c.leaves << " leaves (" << c.retired_leaves << " retired) vs "
      << f.bytes << " in " << f.leaves << " fresh";
  // Between surveys (and the rebalancing of too-deep inserts) the sorted front of a sliding
  // window sits up to five levels deeper than a fresh tree: 14 and 17 against 12 here.
  EXPECT_LE(c.depth, f.depth + 6) << what;
  EXPECT_LE(c.depth, 2 * std::bit_width(live.size() / tree3<>::leaf_size + 1) + 7) << what;
}

TEST(churn_bounds, sliding_window_stays_as_small_and_shallow_as_a_fresh_tree) {
  rng_t rng(5);
  constexpr std::size_t n = 10000;
  tree3<> tree;
  std::deque<item> window;
  std::uint32_t id = 0;
  auto key_at = [&](std::uint32_t i) { vec3 k = uniform_key(rng); k.x() = double(i) / n; return k; };
  for (; id < n; ++id) tree.insert(window.emplace_back(item{id, key_at(id)}));
  for (std::size_t w = 1; w <= 20; ++w) {
    for (std::size_t s = 0; s < n; ++s, ++id) {
      ASSERT_TRUE(tree.erase(window.front()));
      window.pop_front();
      tree.insert(window.emplace_back(item{id, key_at(id)}));
    }
    if (w == 10 || w == 20) expect_within_bounds(tree, {window.begin(), window.end()}, rng, "sliding window");
  }
  ASSERT_NO_THROW(tree.verify());
}

TEST(churn_bounds, random_churn_stays_as_small_and_shallow_as_a_fresh_tree) {
  rng_t rng(6);
  constexpr std::size_t n = 10000;
  tree3<> tree;
  std::vector<item> live;
  std::uint32_t id = 0;
  for (; id < n; ++id) tree.insert(live.emplace_back(item{id, uniform_key(rng)}));
  for (std::size_t w = 1; w <= 20; ++w) {
    for (std::size_t s = 0; s < n; ++s, ++id) {
      const std::size_t at = rng() % live.size();
      ASSERT_TRUE(tree.erase(live[at]));
      live[at] = item{id, uniform_key(rng)};
      tree.insert(live[at]);
    }
    if (w == 10 || w == 20) expect_within_bounds(tree, live, rng, "random churn");
  }
  ASSERT_NO_THROW(tree.verify());
}

TEST(churn_bounds, erase_if_of_most_values_frees_their_leaves) {
  rng_t rng(7);
  tree3<> tree;
  for (std::uint32_t id = 0; id < 50000; ++id) tree.insert(item{id, uniform_key(rng)});
  EXPECT_EQ(tree.erase_if([](const item& v) { return v.id % 10 != 0; }), 45000u);
  std::vector<item> live;
  tree.for_each([&](const item& v) { live.push_back(v); });
  ASSERT_EQ(live.size(), 5000u);
  expect_within_bounds(tree, live, rng, "erase_if");
  EXPECT_EQ(tree.erase_if([](const item&) { return true; }), 5000u);
  EXPECT_TRUE(tree.empty());
  EXPECT_LE(tree.stats().leaves, 1u);
  ASSERT_NO_THROW(tree.verify());
}

}  // namespace
