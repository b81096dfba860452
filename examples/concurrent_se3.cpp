// SPDX-License-Identifier: BSD-3-Clause
// cknn-example: fills one SE(3) kd-tree from every core while the same threads query it, then
// checks a sample of answers against brute force and prints what happened.
//
//   cknn-example [--values N] [--threads T]
#include <cknn/cknn.hpp>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <latch>
#include <random>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

namespace {

using key = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;
using space = cknn::se3<>;

key random_key(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> pos(-250, 250);
  std::normal_distribution<double> gauss;
  Eigen::Quaterniond q(gauss(rng), gauss(rng), gauss(rng), gauss(rng));
  q.normalize();
  return {Eigen::Vector3d(pos(rng), pos(rng), pos(rng)), q};
}

std::size_t parse(const char* flag, const char* text) {
  char* end = nullptr;
  const unsigned long long v = std::strtoull(text, &end, 10);
  if (!end || *end || v == 0) {
    std::fprintf(stderr, "cknn-example: %s needs a positive integer, got '%s'\n", flag, text);
    std::exit(2);
  }
  return static_cast<std::size_t>(v);
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t values = 1'000'000;
  std::size_t threads = std::max(1u, std::thread::hardware_concurrency());
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--values") && i + 1 < argc)
      values = parse("--values", argv[++i]);
    else if (!std::strcmp(argv[i], "--threads") && i + 1 < argc)
      threads = parse("--threads", argv[++i]);
    else {
      std::fprintf(stderr, "usage: cknn-example [--values N] [--threads T]\n");
      return 2;
    }
  }

  const space s{1.0, 100.0};  // position weight 1, rotation weight 100: the paper's SE(3) setting
  cknn::kd_tree<key, space> tree{s};
  std::printf(
      "cknn-example: %zu threads insert %zu SE(3) keys into one kd-tree; each thread runs "
      "a 1-nearest and a 16-nearest query after every insert\n",
      threads, values);

  std::atomic<std::size_t> next{0}, queries{0};
  std::latch start(static_cast<std::ptrdiff_t>(threads));
  const auto t0 = std::chrono::steady_clock::now();
  std::vector<std::thread> pool;
  for (std::size_t t = 0; t < threads; ++t) {
    pool.emplace_back([&, t] {
      std::mt19937_64 rng(1234 + t);
      std::vector<cknn::neighbor<key, double>> out;
      start.arrive_and_wait();
      std::size_t mine = 0;
      // relaxed: `next` only hands out insert tickets; the tree does its own synchronisation.
      while (next.fetch_add(1, std::memory_order_relaxed) < values) {
        tree.insert(random_key(rng));
        const key q = random_key(rng);
        (void)tree.nearest(q);
        tree.nearest(q, 16, out);
        mine += 2;
      }
      queries.fetch_add(mine, std::memory_order_relaxed);  // relaxed: summed after join
    });
  }
  // Progress about once a second while the workers run.
  for (;;) {
    std::this_thread::sleep_for(std::chrono::seconds(1));
    const std::size_t done = std::min(next.load(std::memory_order_relaxed), values);
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("  %6.1f s  %zu / %zu inserted (tree size %zu)\n", secs, done, values, tree.size());
    std::fflush(stdout);
    if (done >= values) break;
  }
  for (auto& th : pool) th.join();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Check a sample of queries against a brute-force scan of the same values.
  cknn::linear<key, space, std::identity, cknn::single_thread> oracle{s};
  tree.for_each([&](const key& k) { oracle.insert(k); });
  std::mt19937_64 rng(99);
  std::vector<cknn::neighbor<key, double>> a, b;
  std::size_t wrong = 0;
  const std::size_t checks = 200;
  for (std::size_t i = 0; i < checks; ++i) {
    const key q = random_key(rng);
    tree.nearest(q, 16, a);
    oracle.nearest(q, 16, b);
    bool same = a.size() == b.size();
    for (std::size_t j = 0; same && j < a.size(); ++j) same = a[j].distance == b[j].distance;
    wrong += same ? 0 : 1;
  }
  cknn::verify(tree);
  const cknn::tree_stats st = cknn::stats(tree);
  std::printf("done in %.2f s: %zu inserts and %zu queries (%.0f operations/s)\n", secs,
              tree.size(), queries.load(), double(tree.size() + queries.load()) / secs);
  std::printf("tree: %zu values in %zu leaves (mean fill %.2f), depth %zu, %.0f bytes per value\n",
              st.values, st.leaves, st.mean_leaf_fill, st.depth,
              double(st.bytes) / double(st.values));
  std::printf("brute-force check of %zu 16-nearest queries: %zu wrong; invariants verified\n",
              checks, wrong);
  return wrong == 0 && oracle.size() == values ? 0 : 1;
}
