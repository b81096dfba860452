// SPDX-License-Identifier: BSD-3-Clause
// Rebuild depth under concurrency: two threads insert keys sorted along x (each subtree they
// leave behind is rebuilt by rebalance), a third erases keys the inserters have finished, a
// fourth queries (nearest, k-nearest) and calls for_each. After each run the tree holds exactly
// the live values, verify() passes and the depth is logarithmic in their number.
// CKNN_STRESS_SCALE (default 1) scales the insert counts; CKNN_DEPTH_RUNS (default 12) the runs.
#include "test_support.hpp"

#include <algorithm>
#include <atomic>
#include <bit>
#include <chrono>
#include <cstdlib>
#include <latch>
#include <thread>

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
using tree_t = cknn::kd_tree<item, cknn::l2<3>, key_of_item>;

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}

constexpr std::size_t inserters = 2;
constexpr std::uint32_t erase_every =
    6;  // the eraser removes inserted key i of a thread iff i % 6 == 0

struct run_result {
  std::size_t live = 0, depth = 0, rebuilds = 0;
};

run_result run_once(std::size_t per_thread, std::uint64_t seed) {
  const std::size_t total = inserters * per_thread;
  // Thread t's i-th key is the (t * per_thread + i)-th point along a line in x: each stream
  // advances through its own sorted range, so a stream that ends (or crosses a split between the
  // ranges) never reaches its deepest leaves again.
  std::vector<vec3> keys(total);
  for (std::size_t t = 0; t < inserters; ++t)
    for (std::size_t i = 0; i < per_thread; ++i) {
      const double x = double(t * per_thread + i) / double(total);
      keys[t * per_thread + i] = vec3(x, 0.5 * x, -x);
    }
  tree_t tree;
  std::array<std::atomic<std::uint32_t>, inserters> done{};
  std::atomic<std::size_t> inserting{inserters}, wrong{0};
  std::latch start(inserters + 2);
  std::vector<std::thread> pool;
  for (std::size_t t = 0; t < inserters; ++t)
    pool.emplace_back([&, t] {
      start.arrive_and_wait();
      for (std::uint32_t i = 0; i < per_thread; ++i) {
        const auto id = static_cast<std::uint32_t>(t * per_thread + i);
        tree.insert(item{id, keys[id]});
        done[t].store(i + 1, std::memory_order_release);
      }
      inserting.fetch_sub(1, std::memory_order_release);
    });
  pool.emplace_back([&] {  // the eraser: every erase_every-th key each inserter has finished
    std::array<std::uint32_t, inserters> next{};
    start.arrive_and_wait();
    for (;;) {
      const bool last = inserting.load(std::memory_order_acquire) == 0;  // then done[] is final
      for (std::size_t t = 0; t < inserters; ++t) {
        const std::uint32_t upto = done[t].load(std::memory_order_acquire);
        for (; next[t] < upto; ++next[t]) {
          if (next[t] % erase_every != 0) continue;
          const auto id = static_cast<std::uint32_t>(t * per_thread + next[t]);
          if (!tree.erase(item{id, keys[id]})) wrong.fetch_add(1, std::memory_order_relaxed);
        }
      }
      if (last) return;
      std::this_thread::yield();
    }
  });
  pool.emplace_back([&] {  // the querier
    rng_t rng(seed);
    std::uniform_real_distribution<double> u(0, 1);
    std::vector<cknn::neighbor<item, double>> out;
    start.arrive_and_wait();
    for (std::size_t q = 0; inserting.load(std::memory_order_acquire) != 0; ++q) {
      const double x = u(rng);
      const vec3 key(x, 0.5 * x, -x);
      const auto best = tree.nearest(key);
      if (best && best->value.id >= total) wrong.fetch_add(1, std::memory_order_relaxed);
      tree.nearest(key, 8, out);
      for (const auto& n : out)
        if (n.value.id >= total) wrong.fetch_add(1, std::memory_order_relaxed);
      if (q % 64 == 0) {
        std::size_t seen = 0;
        tree.for_each([&](const item&) { ++seen; });
        if (seen > total) wrong.fetch_add(1, std::memory_order_relaxed);
      }
    }
  });
  for (auto& th : pool) th.join();
  EXPECT_EQ(wrong.load(), 0u) << "an erase missed a finished insert, or a query returned a phantom";

  std::vector<std::uint32_t> want;
  for (std::size_t t = 0; t < inserters; ++t)
    for (std::uint32_t i = 0; i < per_thread; ++i)
      if (i % erase_every != 0) want.push_back(static_cast<std::uint32_t>(t * per_thread + i));
  std::vector<std::uint32_t> ids;
  ids.reserve(want.size());
  tree.for_each([&](const item& v) { ids.push_back(v.id); });
  std::sort(ids.begin(), ids.end());
  EXPECT_EQ(tree.size(), want.size());
  EXPECT_TRUE(ids == want) << "the stored ids differ from the live ones";
  EXPECT_NO_THROW(cknn::verify(tree));
  const cknn::tree_stats st = cknn::stats(tree);
  return {want.size(), st.depth, st.rebuilds};
}

TEST(rebuild_depth, sorted_inserts_beside_erases_and_queries_stay_logarithmic) {
  const double scale = env_or("CKNN_STRESS_SCALE", 1);
  const auto per_thread = std::max<std::size_t>(2000, static_cast<std::size_t>(100'000 * scale));
  const auto runs = static_cast<std::size_t>(env_or("CKNN_DEPTH_RUNS", 12));
  for (std::size_t r = 0; r < runs; ++r) {
    SCOPED_TRACE("run " + std::to_string(r));
    const run_result res = run_once(per_thread, 1000 + r);
    // Contract (rebuild.hpp): every insert deeper than depth_limit(n) = 2 log2(n / leaf) + 6 is
    // rebalanced; + 6 margin.
    const std::size_t bound =
        2 * std::size_t(std::bit_width(res.live / tree_t::leaf_size + 1)) + 12;
    std::printf("run %zu: %zu live values, depth %zu (bound %zu), %zu rebuilds\n", r, res.live,
                res.depth, bound, res.rebuilds);
    EXPECT_LE(res.depth, bound) << "depth must stay logarithmic in the live values";
  }
}

}  // namespace
