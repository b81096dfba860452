// SPDX-License-Identifier: BSD-3-Clause
// Churn: long runs of erases and inserts (and erase_if) must leave a tree that answers exactly,
// holds exactly the live values, and stays as small and shallow as a tree built from them.
//   churn_stress.*: threads erasing (one value or a range at a time), inserting, querying and
//     calling erase_if on one tree, then an exact multiset check and verify();
//   churn_differential.*: long random mixed sequences against cknn::linear, and with id values
//     (equal keys under different ids) against the model's exact id set (seed printed on
//     failure; CKNN_CHURN_SEED replays one);
//   range_erase.*: erase(range) on R^3, SO(3) and SE(3) with uniform, grid and duplicate keys
//     removes exactly the ids listed (ties, shared keys, ids listed twice or never inserted);
//   churn_bounds.*: bytes, depth and erased slots after 20 windows of sliding-window and random
//     churn;
//   churn_compaction.*: an erase (or erase_if) that leaves a quarter of a leaf dead compacts it
//     and tightens its region, so queries neither scan the dead slots nor enter the leaf for
//     keys that were erased.
#include "test_support.hpp"

#include <algorithm>
#include <atomic>
#include <cstdlib>
#include <deque>
#include <latch>
#include <limits>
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
  constexpr std::uint32_t stride = 1u << 24;                  // churner t issues ids t * stride + i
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
        if (t == 1 && mine.size() >= window + 8) {  // random churn erases eight at a time, by range
          std::vector<item> batch;
          for (int j = 0; j < 8; ++j) {
            const std::size_t at =
                std::uniform_int_distribution<std::size_t>(0, mine.size() - 1)(rng);
            batch.push_back(mine[at]);
            mine.erase(mine.begin() + static_cast<std::ptrdiff_t>(at));
          }
          const auto kept = static_cast<std::size_t>(
              std::count_if(batch.begin(), batch.end(), [&](const item& b) { return !doomed(b); }));
          const std::size_t erased = tree.erase(batch);
          if (erased < kept)
            wrong.fetch_add(1);  // only erase_if may have taken some first
          else
            doomed_erased[1] += erased - kept;
          if (tree.erase(batch) != 0) wrong.fetch_add(1);  // exactly one copy of each was stored
          continue;
        }
        if (t == 1 || mine.size() <= window) continue;
        const item gone = mine.front();  // the window erases its oldest, one at a time
        mine.pop_front();
        const bool erased = tree.erase(gone);
        if (doomed(gone))
          doomed_erased[static_cast<std::size_t>(t)] += erased ? 1 : 0;
        else if (!erased)
          wrong.fetch_add(1);  // only erase_if may have taken it first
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
        if (t >= churners || i >= issued[t].load(std::memory_order_acquire) + 64)
          wrong.fetch_add(1);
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
  for (std::size_t t = 0; t < churners; ++t)
    inserted += doomed_inserted[t], erased += doomed_erased[t];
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
  ASSERT_NO_THROW(cknn::verify(tree));
  const cknn::tree_stats s = cknn::stats(tree);
  EXPECT_LE(s.depth, 2 * std::bit_width(expected.size() / tree3<>::leaf_size + 1) + 7)
      << "depth " << s.depth;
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
      if (coin(rng) < 0.05 && !live.empty()) k = live[rng() % live.size()].key;   // a duplicate key
      const item v{next_id++, k};
      tree.insert(v);
      live.push_back(v);
    } else if (r < 0.995) {
      // Erase the oldest (window) or a random live value; now and then a value never inserted.
      if (coin(rng) < 0.03) {
        ASSERT_FALSE(tree.erase(item{next_id + 1000000, uniform_key(rng)})) << "op " << op;
        continue;
      }
      if (coin(rng) < 0.1) {
        // A range erase of up to 40 values: the oldest, random ones (some listed twice: the
        // second finds nothing) and a few never inserted.
        std::vector<item> batch;
        std::unordered_set<std::uint32_t> listed;
        const std::size_t m = 1 + rng() % 40;
        for (std::size_t j = 0; j < m; ++j) {
          const double c = coin(rng);
          if (c < 0.1)
            batch.push_back(item{next_id + 1000000 + std::uint32_t(j), uniform_key(rng)});
          else if (c < 0.2 && !batch.empty())
            batch.push_back(batch[rng() % batch.size()]);
          else
            batch.push_back(live[c < 0.5 ? std::min(j, live.size() - 1) : rng() % live.size()]);
        }
        for (const item& v : batch) listed.insert(v.id);
        const auto before = live.size();
        live.erase(std::remove_if(live.begin(), live.end(),
                                  [&](const item& v) { return listed.count(v.id) != 0; }),
                   live.end());
        ASSERT_EQ(tree.erase(batch), before - live.size()) << "op " << op;
        ASSERT_EQ(tree.erase(batch), 0u) << "op " << op;
        ASSERT_EQ(tree.size(), live.size()) << "op " << op;
        continue;
      }
      const std::size_t at = coin(rng) < 0.5 ? 0 : rng() % live.size();
      ASSERT_TRUE(tree.erase(live[at])) << "op " << op;
      live.erase(live.begin() + static_cast<std::ptrdiff_t>(at));
    } else {
      const std::uint32_t mod = 3 + static_cast<std::uint32_t>(rng() % 20),
                          rem = static_cast<std::uint32_t>(rng() % mod);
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
      ASSERT_NO_THROW(cknn::verify(tree)) << "op " << op;
    }
  }
  ASSERT_NO_THROW(cknn::verify(tree));
}

/// Ids into a table of keys, as a planner stores its nodes: where ids share a key, erase must
/// remove the id asked for, and an id erased before must not take another id's slot.
struct key_of_id {
  const std::vector<vec3>* keys;
  const vec3& operator()(std::uint32_t i) const { return (*keys)[i]; }
};

TEST(churn_differential, id_values_erase_exactly_the_id_asked_for) {
  const std::uint64_t seed = seed_or_random();
  SCOPED_TRACE("seed " + std::to_string(seed) + " (set CKNN_CHURN_SEED to replay)");
  rng_t rng(seed);
  const std::size_t ops = 60000;
  std::vector<vec3> keys;
  keys.reserve(ops + 1);  // never reallocated: the tree reads keys through the table
  cknn::kd_tree<std::uint32_t, cknn::l2<3>, key_of_id> tree({}, key_of_id{&keys});
  std::vector<std::uint32_t> live;
  std::vector<std::uint32_t> gone;  // erased ids, whose keys other live ids may share
  std::uniform_real_distribution<double> coin(0, 1);
  std::vector<cknn::neighbor<std::uint32_t, double>> got;
  for (std::size_t op = 0; op < ops; ++op) {
    if (coin(rng) < 0.55 || live.empty()) {
      // A fifth of the keys repeat a live key, so erases must tell ids with equal keys apart.
      keys.push_back(coin(rng) < 0.2 && !live.empty() ? keys[live[rng() % live.size()]]
                                                      : uniform_key(rng));
      const auto id = static_cast<std::uint32_t>(keys.size() - 1);
      tree.insert(id);
      live.push_back(id);
    } else if (coin(rng) < 0.9 || gone.empty()) {
      const std::size_t at = rng() % live.size();
      ASSERT_TRUE(tree.erase(live[at])) << "op " << op;
      gone.push_back(live[at]);
      live[at] = live.back();
      live.pop_back();
    } else {
      // An id erased before, its key possibly still held by a live id: nothing to erase.
      ASSERT_FALSE(tree.erase(gone[rng() % gone.size()])) << "op " << op;
    }
    ASSERT_EQ(tree.size(), live.size()) << "op " << op;
  }
  std::vector<std::uint32_t> stored;
  tree.for_each([&](std::uint32_t id) { stored.push_back(id); });
  std::sort(stored.begin(), stored.end());
  std::sort(live.begin(), live.end());
  ASSERT_EQ(stored, live);         // the live ids exactly, each once
  for (std::uint32_t id : live) {  // every live id is found at distance 0 among its equal keys
    tree.within(keys[id], 0.0, got);
    ASSERT_TRUE(std::any_of(got.begin(), got.end(), [&](const auto& g) { return g.value == id; }))
        << "id " << id;
  }
  ASSERT_NO_THROW(cknn::verify(tree));
}

/// Ids into a table of keys of any space.
template <class Space>
struct key_of_table {
  const std::vector<typename Space::key_type>* keys;
  const typename Space::key_type& operator()(std::uint32_t i) const { return (*keys)[i]; }
};

template <class Space>
class range_erase : public ::testing::Test {};
using range_erase_spaces = ::testing::Types<cknn::l2<3>, cknn::so3<>, cknn::se3<>>;
TYPED_TEST_SUITE(range_erase, range_erase_spaces);

// The range erase interleaves its descents (SO(3) and SE(3) through volume nodes too) and falls
// back to the one-value descent on a tie: grid and duplicate keys make ties and shared keys, so
// it must tell ids with equal keys apart and search both sides of a split equal to a coordinate.
TYPED_TEST(range_erase, removes_exactly_the_listed_ids_on_every_shape) {
  using space = TypeParam;
  const std::uint64_t seed = seed_or_random();
  SCOPED_TRACE("seed " + std::to_string(seed) + " (set CKNN_CHURN_SEED to replay)");
  rng_t rng(seed);
  const space s = gen<space>::make();
  for (shape sh : {shape::uniform, shape::grid, shape::duplicates}) {
    SCOPED_TRACE(name(sh));
    constexpr std::uint32_t n = 6000;
    std::vector<typename space::key_type> keys;
    keys.reserve(n + n / 10);  // never reallocated: the tree reads keys through the table
    for (std::uint32_t i = 0; i < n + n / 10; ++i) keys.push_back(gen<space>::key(s, rng, sh));
    cknn::kd_tree<std::uint32_t, space, key_of_table<space>> tree(s, key_of_table<space>{&keys});
    for (std::uint32_t i = 0; i < n; ++i) tree.insert(i);  // ids n .. n + n / 10 are never inserted
    std::vector<std::uint32_t> batch;
    std::vector<bool> gone(n, false);
    std::size_t expected = 0;
    for (std::uint32_t i = 0; i < n; ++i) {
      if (rng() % 2) continue;
      batch.push_back(i);
      if (rng() % 10 == 0) batch.push_back(i);  // listed twice: removed once
      expected += !gone[i];
      gone[i] = true;
    }
    for (std::uint32_t i = n; i < n + n / 10; i += 3)
      batch.push_back(i);  // absent, keys shared or not
    std::shuffle(batch.begin(), batch.end(), rng);
    ASSERT_EQ(tree.erase(batch), expected);
    ASSERT_EQ(tree.size(), n - expected);
    std::vector<std::uint32_t> stored, want;
    tree.for_each([&](std::uint32_t id) { stored.push_back(id); });
    for (std::uint32_t i = 0; i < n; ++i)
      if (!gone[i]) want.push_back(i);
    std::sort(stored.begin(), stored.end());
    ASSERT_EQ(stored, want);
    ASSERT_NO_THROW(cknn::verify(tree));
    ASSERT_EQ(tree.erase(batch), 0u);  // nothing listed is left
    // A range of another element type, converted to the tree's value type, erases the same way.
    const std::vector<std::uint64_t> rest(
        want.begin(), want.begin() + static_cast<std::ptrdiff_t>(want.size() / 2));
    ASSERT_EQ(tree.erase(rest), want.size() / 2);
    ASSERT_EQ(tree.size(), want.size() - want.size() / 2);
    ASSERT_NO_THROW(cknn::verify(tree));
  }
}

TEST(range_erase, an_invalid_key_throws_before_anything_is_erased) {
  std::vector<vec3> keys{{0, 0, 0}, {1, 0, 0}, {0, std::numeric_limits<double>::quiet_NaN(), 0}};
  cknn::kd_tree<std::uint32_t, cknn::l2<3>, key_of_id> tree({}, key_of_id{&keys});
  tree.insert(0u), tree.insert(1u);
  const std::vector<std::uint32_t> batch{0, 1, 2};
  EXPECT_THROW(tree.erase(batch), std::invalid_argument);
  EXPECT_EQ(tree.size(), 2u);
  EXPECT_EQ(tree.erase(std::vector<std::uint32_t>{}), 0u);
  EXPECT_EQ(tree.erase(std::vector<std::uint32_t>{1, 0}), 2u);
  EXPECT_TRUE(tree.empty());
}

// ---- bounds -------------------------------------------------------------------------------------

/// A tree built by inserting the live values in random order: what churn is compared with.
tree3<> fresh_copy(std::vector<item> values, rng_t& rng) {
  std::shuffle(values.begin(), values.end(), rng);
  tree3<> fresh;
  for (const item& v : values) fresh.insert(v);
  return fresh;
}

void expect_within_bounds(const tree3<>& churned, const std::vector<item>& live, rng_t& rng,
                          const char* what) {
  const tree3<> fresh = fresh_copy({live.begin(), live.end()}, rng);
  const cknn::tree_stats c = cknn::stats(churned), f = cknn::stats(fresh);
  EXPECT_EQ(c.values, live.size()) << what;
  // Without tightening these churns ended at 2.8x to 3.4x the bytes of a fresh tree.
  EXPECT_LE(double(c.bytes), 1.25 * double(f.bytes))
      << what << ": " << c.bytes << " bytes in " << c.leaves << " leaves (" << c.retired_leaves
      << " retired) vs " << f.bytes << " in " << f.leaves << " fresh";
  // Between surveys (and the rebalancing of too-deep inserts) the sorted front of a sliding
  // window sits up to five levels deeper than a fresh tree: 14 and 17 against 12 here.
  EXPECT_LE(c.depth, f.depth + 6) << what;
  EXPECT_LE(c.depth, 2 * std::bit_width(live.size() / tree3<>::leaf_size + 1) + 7) << what;
  // Every query scans the erased slots of the leaves it enters. Leaves compacted only once full
  // kept one erased slot for every five live values after random churn; a leaf is now compacted
  // once a quarter of its live count is dead, which leaves about one in twelve.
  EXPECT_LE(6 * c.erased_slots, c.values) << what << ": " << c.erased_slots << " erased slots";
}

TEST(churn_bounds, sliding_window_stays_as_small_and_shallow_as_a_fresh_tree) {
  rng_t rng(5);
  constexpr std::size_t n = 10000;
  tree3<> tree;
  std::deque<item> window;
  std::uint32_t id = 0;
  auto key_at = [&](std::uint32_t i) {
    vec3 k = uniform_key(rng);
    k.x() = double(i) / n;
    return k;
  };
  for (; id < n; ++id) tree.insert(window.emplace_back(item{id, key_at(id)}));
  for (std::size_t w = 1; w <= 20; ++w) {
    for (std::size_t s = 0; s < n; ++s, ++id) {
      ASSERT_TRUE(tree.erase(window.front()));
      window.pop_front();
      tree.insert(window.emplace_back(item{id, key_at(id)}));
    }
    if (w == 10 || w == 20)
      expect_within_bounds(tree, {window.begin(), window.end()}, rng, "sliding window");
  }
  ASSERT_NO_THROW(cknn::verify(tree));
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
  ASSERT_NO_THROW(cknn::verify(tree));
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
  EXPECT_LE(cknn::stats(tree).leaves, 1u);
  ASSERT_NO_THROW(cknn::verify(tree));
}

// ---- compaction ---------------------------------------------------------------------------------

/// L2 on R^3 that counts, per thread, the key distances a query evaluates.
struct counting_l2 : cknn::l2<3> {
  static std::size_t& keys() {
    thread_local std::size_t n = 0;
    return n;
  }
  double rdistance(const double* a, const double* b) const noexcept {
    ++keys();
    return cknn::l2<3>::rdistance(a, b);
  }
};
using counted_tree = cknn::kd_tree<item, counting_l2, key_of_item>;

/// One leaf: `near` values in the unit cube, then `far` values around (50, 50, 50).
counted_tree near_and_far(std::vector<item>& near, std::vector<item>& far, rng_t& rng) {
  counted_tree tree;
  std::uniform_real_distribution<double> u(0, 1);
  std::uint32_t id = 0;
  for (int i = 0; i < 16; ++i) tree.insert(near.emplace_back(item{id++, {u(rng), u(rng), u(rng)}}));
  for (int i = 0; i < 4; ++i)
    tree.insert(far.emplace_back(item{id++, {50 + u(rng), 50 + u(rng), 50 + u(rng)}}));
  return tree;
}

/// After the far values are gone, a query next to where they were must not scan the leaf:
/// the region that bounds it holds only the near values again.
void expect_far_query_scans_nothing(const counted_tree& tree, const std::vector<item>& near) {
  const cknn::tree_stats s = cknn::stats(tree);
  EXPECT_EQ(s.values, near.size());
  EXPECT_EQ(s.erased_slots, 0u) << "the leaf was not compacted";
  std::vector<counted_tree::neighbor_type> got;
  counting_l2::keys() = 0;
  tree.within(vec3(50, 50, 50), 10.0, got);
  EXPECT_TRUE(got.empty());
  EXPECT_EQ(counting_l2::keys(), 0u)
      << "the query scanned the leaf: its region still holds the erased keys";
  const auto nearest = tree.nearest(vec3(50, 50, 50));
  ASSERT_TRUE(nearest.has_value());
  double best = std::numeric_limits<double>::infinity();
  for (const item& v : near) best = std::min(best, (v.key - vec3(50, 50, 50)).norm());
  EXPECT_EQ(nearest->distance, best);
  ASSERT_NO_THROW(cknn::verify(tree));
}

TEST(churn_compaction, erase_compacts_the_leaf_and_tightens_its_region) {
  rng_t rng(8);
  std::vector<item> near, far;
  counted_tree tree = near_and_far(near, far, rng);
  for (std::size_t i = 0; i < far.size(); ++i) {
    EXPECT_EQ(cknn::stats(tree).erased_slots, i)
        << "compacted before a quarter of the live values was dead";
    ASSERT_TRUE(tree.erase(far[i]));
  }
  expect_far_query_scans_nothing(tree, near);
  for (const item& v : near)
    tree.insert(item{v.id + 100, v.key + vec3(0.5, 0, 0)});  // the leaf grows again
  ASSERT_NO_THROW(cknn::verify(tree));
  EXPECT_EQ(tree.size(), 32u);
}

TEST(churn_compaction, erase_if_compacts_the_leaf_and_tightens_its_region) {
  rng_t rng(9);
  std::vector<item> near, far;
  counted_tree tree = near_and_far(near, far, rng);
  EXPECT_EQ(tree.erase_if([](const item& v) { return v.key.x() > 10; }), far.size());
  expect_far_query_scans_nothing(tree, near);
}

}  // namespace
