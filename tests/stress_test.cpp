// SPDX-License-Identifier: BSD-3-Clause
// Concurrency stress: 2 to 64 threads on 2 cores (oversubscribed on purpose) insert and query one
// kd_tree over l2<3>, so3<> and se3<>, under the concurrent policy and (fewer cases) the locked
// one. Checked while running:
//   visibility  -- a value whose insert a thread has seen completed (release/acquire on a counter)
//                  is found at distance 0 by an exact-key query;
//   Lemma 3     -- a value a thread has found once it keeps finding;
//   no phantoms -- every result was inserted (its insert had begun before the query ended) and
//                  carries its true distance;
//   exactness   -- sampled k-nearest answers are exact for some set between "inserted before the
//                  query began" and "begun before it ended" (brute force over ids).
// Checked at the end: size() and for_each give exactly the inserted multiset; verify() passes.
// CKNN_STRESS_SCALE (default 1) scales the insert counts (the TSan build uses a small scale).
// Each case also stops inserting after CKNN_STRESS_SECONDS (default 60), so that a slow machine
// cannot hang CI; every case prints how many inserts it did, and one that the deadline stopped
// before a quarter of its planned inserts fails.
#include "test_support.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cstdlib>
#include <latch>
#include <mutex>
#include <thread>

namespace {

using namespace cknn_test;

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}

template <class Space, class Policy>
struct stress {
  using key = typename Space::key_type;
  struct item {
    std::uint32_t id;
    key k;
  };
  struct key_of {
    const key& operator()(const item& i) const { return i.k; }
  };
  using tree_t = cknn::kd_tree<item, Space, key_of, Policy>;

  const Space space;
  const std::size_t threads;
  const std::size_t per_thread;
  const std::uint64_t seed;
  const bool sorted;

  std::vector<key> keys;  // keys[t * per_thread + i]: thread t's i-th insert, made up front
  std::vector<typename Space::scalar> flats;  // their stored forms, for fast brute force
  std::vector<std::atomic<std::uint32_t>> started, done;  // per thread: inserts begun / completed
  std::atomic<std::size_t> failures{0};
  std::mutex first_mutex;
  std::string first_failure;

  void fail(const std::string& what) {
    if (failures.fetch_add(1, std::memory_order_relaxed) == 0) {  // relaxed: a tally
      std::lock_guard lock(first_mutex);
      first_failure = what;
    }
  }

  /// sorted: the keys lie on a line and all threads together insert them in increasing order
  /// (the adversarial order that makes the tree rebuild subtrees while others insert and query).
  stress(Space s, std::size_t t, std::size_t total, std::uint64_t sd, bool sorted_line = false)
      : space(std::move(s)),
        threads(t),
        per_thread(std::max<std::size_t>(1, total / t)),
        seed(sd),
        sorted(sorted_line),
        started(t),
        done(t) {
    rng_t rng(seed);
    keys.reserve(threads * per_thread);
    for (std::size_t i = 0; i < threads * per_thread; ++i)
      keys.push_back(gen<Space>::key(space, rng, i % 7 == 0 ? shape::duplicates : shape::uniform));
    if constexpr (std::is_same_v<key, Eigen::Vector3d>) {
      if (sorted_line)  // thread t's i-th key is the (i * threads + t)-th point along the line
        for (std::size_t i = 0; i < keys.size(); ++i) {
          const double x =
              double((i % per_thread) * threads + i / per_thread) / double(keys.size());
          keys[i] = Eigen::Vector3d(x, 2 * x, -x);
        }
    }
    flats.resize(keys.size() * space.dimension());
    for (std::size_t i = 0; i < keys.size(); ++i)
      space.encode(keys[i], flats.data() + i * space.dimension());
  }

  /// True distance from an encoded query to value id, computed as the structures compute it.
  typename Space::scalar dist(const std::vector<typename Space::scalar>& q,
                              std::uint32_t id) const {
    return space.unreduce(
        space.rdistance(q.data(), flats.data() + std::size_t{id} * space.dimension()));
  }

  void worker(tree_t& tree, std::size_t t, std::latch& start,
              std::chrono::steady_clock::time_point deadline) {
    rng_t rng(seed * 1000 + t);
    std::vector<cknn::neighbor<item, typename Space::scalar>> out;
    std::vector<std::uint32_t> lower(threads), upper(threads);
    std::vector<typename Space::scalar> qflat(space.dimension());
    std::uint32_t remembered = 0;
    bool have_remembered = false;
    constexpr std::size_t k = 8;
    start.arrive_and_wait();
    for (std::uint32_t i = 0; i < per_thread; ++i) {
      if (i % 256 == 0 && std::chrono::steady_clock::now() > deadline) return;
      const auto id = static_cast<std::uint32_t>(t * per_thread + i);
      // relaxed is enough for `started`: the insert's own [leaf.publish] orders it for any query
      // that sees the value, and the query reads `started` after it (the no-phantom bound).
      started[t].store(i + 1, std::memory_order_relaxed);
      tree.insert(item{id, keys[id]});
      // release: a thread that acquires i + 1 here has the insert of id happen before it.
      done[t].store(i + 1, std::memory_order_release);

      // Visibility: a completed insert of another thread, found through its exact key.
      const std::size_t u = rng() % threads;
      const std::uint32_t c = done[u].load(std::memory_order_acquire);
      if (c > 0) {
        const auto seen = static_cast<std::uint32_t>(u * per_thread + rng() % c);
        tree.within(keys[seen], 0, out);
        if (std::none_of(out.begin(), out.end(), [&](const auto& n) { return n.value.id == seen; }))
          fail("visibility: id " + std::to_string(seen) + " completed but not found");
        else if (!have_remembered)
          remembered = seen, have_remembered = true;
      }
      // Lemma 3: what this thread found once, it keeps finding.
      if (have_remembered && i % 4 == 0) {
        tree.within(keys[remembered], 0, out);
        if (std::none_of(out.begin(), out.end(),
                         [&](const auto& n) { return n.value.id == remembered; }))
          fail("Lemma 3: id " + std::to_string(remembered) + " was found once, then lost");
      }
      // k-nearest of a fresh key: no phantoms, exact distances, and (sampled) exactness.
      for (std::size_t v = 0; v < threads; ++v) lower[v] = done[v].load(std::memory_order_acquire);
      const key q = gen<Space>::key(space, rng, shape::uniform);
      space.encode(q, qflat.data());
      tree.nearest(q, k, out);
      for (std::size_t v = 0; v < threads; ++v)
        upper[v] = started[v].load(std::memory_order_relaxed);
      for (const auto& n : out) {
        const std::size_t owner = n.value.id / per_thread, index = n.value.id % per_thread;
        if (owner >= threads || index >= upper[owner])
          fail("phantom: id " + std::to_string(n.value.id) + " had not begun its insert");
        else if (n.distance != dist(qflat, n.value.id))
          fail("distance of id " + std::to_string(n.value.id) + " is not its true distance");
      }
      for (std::size_t r = 1; r < out.size(); ++r)
        if (out[r].distance < out[r - 1].distance) fail("results not sorted");
      if (i % 512 == 0) check_exact(qflat, k, out, lower);
    }
  }

  /// Every value inserted before the query began that is strictly closer than the k-th result
  /// (every such value, if fewer than k came back) must be among the results, and there are
  /// min(k, |before|) results at least.
  template <class Result>
  void check_exact(const std::vector<typename Space::scalar>& q, std::size_t k, const Result& out,
                   const std::vector<std::uint32_t>& lower) {
    std::size_t before = 0;
    for (std::uint32_t c : lower) before += c;
    if (out.size() < std::min(k, before)) {
      fail("only " + std::to_string(out.size()) + " results with " + std::to_string(before) +
           " values inserted");
      return;
    }
    const auto worst =
        out.empty() ? std::numeric_limits<typename Space::scalar>::infinity() : out.back().distance;
    for (std::size_t v = 0; v < threads; ++v)
      for (std::uint32_t j = 0; j < lower[v]; ++j) {
        const auto id = static_cast<std::uint32_t>(v * per_thread + j);
        if (out.size() == k && !(dist(q, id) < worst)) continue;
        if (std::none_of(out.begin(), out.end(), [&](const auto& n) { return n.value.id == id; }))
          fail("k-nearest missed id " + std::to_string(id) + " inserted before the query");
      }
  }

  void run() {
    SCOPED_TRACE("seed " + std::to_string(seed) + ", " + std::to_string(threads) + " threads, " +
                 std::to_string(per_thread) + " inserts each");
    tree_t tree{space};
    const auto deadline =
        std::chrono::steady_clock::now() +
        std::chrono::milliseconds(static_cast<long>(1000 * env_or("CKNN_STRESS_SECONDS", 60)));
    std::latch start(static_cast<std::ptrdiff_t>(threads));
    std::vector<std::thread> pool;
    for (std::size_t t = 0; t < threads; ++t)
      pool.emplace_back([&, t] { worker(tree, t, start, deadline); });
    for (auto& th : pool) th.join();
    EXPECT_EQ(failures.load(), 0u) << "first failure: " << first_failure;

    std::size_t expected = 0;
    for (auto& d : done) expected += d.load();
    const std::size_t planned = threads * per_thread;
    std::printf("%zu of %zu planned inserts done%s\n", expected, planned,
                expected < planned ? " (stopped by CKNN_STRESS_SECONDS)" : "");
    EXPECT_GE(4 * expected, planned)
        << "the deadline stopped the case before a quarter of its inserts";
    ASSERT_EQ(tree.size(), expected);
    std::vector<std::uint32_t> ids;
    ids.reserve(expected);
    tree.for_each([&](const item& it) { ids.push_back(it.id); });
    std::sort(ids.begin(), ids.end());
    std::vector<std::uint32_t> want;
    for (std::size_t t = 0; t < threads; ++t)
      for (std::uint32_t i = 0; i < done[t].load(); ++i)
        want.push_back(static_cast<std::uint32_t>(t * per_thread + i));
    ASSERT_EQ(ids.size(), want.size()) << "lost or duplicated values";
    EXPECT_TRUE(ids == want) << "the stored ids differ from the inserted ones";
    EXPECT_NO_THROW(cknn::verify(tree));
    const cknn::tree_stats st = cknn::stats(tree);
    std::printf("%zu threads: depth %zu, %zu rebuilds, %zu inserts waited for a leaf lock\n",
                threads, st.depth, st.rebuilds, st.lock_waits);
    if (sorted) {
      EXPECT_GT(st.rebuilds, 0u) << "sorted input must have rebuilt subtrees concurrently";
    }
    EXPECT_LE(st.depth, 2 * std::size_t(std::bit_width(expected / 8 + 1)) + 12)
        << "depth must stay logarithmic";
  }
};

template <class Policy = cknn::concurrent, class Space>
void run(Space s, std::size_t threads, double inserts, std::uint64_t seed, bool sorted = false) {
  const auto total = static_cast<std::size_t>(inserts * env_or("CKNN_STRESS_SCALE", 1.0));
  stress<Space, Policy>(std::move(s), threads, std::max<std::size_t>(total, threads), seed, sorted)
      .run();
}

// Concurrent: 1.3 million inserts in all at scale 1.
TEST(stress, l2_two_threads) { run(cknn::l2<3>{}, 2, 200'000, 1); }
TEST(stress, l2_eight_threads) { run(cknn::l2<3>{}, 8, 200'000, 2); }
TEST(stress, l2_sixty_four_threads) { run(cknn::l2<3>{}, 64, 100'000, 3); }
TEST(stress, l2_sorted_line_eight_threads_rebuilds) { run(cknn::l2<3>{}, 8, 100'000, 9, true); }
TEST(stress, so3_two_threads) { run(cknn::so3<>{}, 2, 150'000, 4); }
TEST(stress, so3_sixteen_threads) { run(cknn::so3<>{}, 16, 150'000, 5); }
TEST(stress, se3_two_threads) { run(paper_se3(), 2, 200'000, 6); }
TEST(stress, se3_eight_threads) { run(paper_se3(), 8, 100'000, 7); }
TEST(stress, se3_sixty_four_threads) { run(paper_se3(), 64, 100'000, 8); }
// Locked: 200,000 inserts at scale 1; every insert excludes every query, so fewer.
TEST(stress, locked_l2_eight_threads) { run<cknn::locked>(cknn::l2<3>{}, 8, 50'000, 10); }
TEST(stress, locked_l2_sorted_line_eight_threads_rebuilds) {
  run<cknn::locked>(cknn::l2<3>{}, 8, 50'000, 11, true);
}
TEST(stress, locked_so3_sixteen_threads) { run<cknn::locked>(cknn::so3<>{}, 16, 50'000, 12); }
TEST(stress, locked_se3_sixty_four_threads) { run<cknn::locked>(paper_se3(), 64, 50'000, 13); }

}  // namespace
