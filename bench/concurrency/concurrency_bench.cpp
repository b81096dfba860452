// SPDX-License-Identifier: BSD-3-Clause
// cknn-concurrency-bench: the measurements of the concurrency issue, on this machine.
//   memory      bytes per stored value after 10^6 SE(3) inserts: concurrent from 2 threads vs
//               single_thread from 1 (the reclaimer must keep the ratio under 1.15);
//   reclaim     the cost of the reclaimer's read guard against a 16-nearest SE(3) query;
//   lock waits  how often an insert finds its leaf locked (Lemma 4), 2 threads, uniform R^3,
//               per tree-size decade, next to the paper's 1 - ((L-1)/L)^(p-1);
//   degenerate  10^6 identical keys, keys on a line, one rotation as q and -q, sorted keys:
//               insert time against uniform keys (limit 3x), depth, bytes per value, exactness.
// Prints Markdown tables; every figure is the median of --repeats runs (default 3).
//
//   cknn-concurrency-bench [--values N] [--repeats R] [--quick]
#include <cknn/cknn.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <latch>
#include <random>
#include <string>
#include <thread>
#include <vector>

namespace {

using clock_type = std::chrono::steady_clock;
using pose = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;

double seconds_since(clock_type::time_point t0) {
  return std::chrono::duration<double>(clock_type::now() - t0).count();
}
double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}
template <class F>
double median_time(int repeats, F&& f) {
  std::vector<double> t;
  for (int r = 0; r < repeats; ++r) t.push_back(f());
  return median(t);
}

Eigen::Quaterniond random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> g;
  return Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized();
}
std::vector<pose> random_poses(std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-250, 250);
  std::vector<pose> v;
  v.reserve(n);
  for (std::size_t i = 0; i < n; ++i)
    v.emplace_back(Eigen::Vector3d(u(rng), u(rng), u(rng)), random_rotation(rng));
  return v;
}

/// Inserts `keys` into `tree` from `threads` threads (interleaved), returns seconds.
template <class Tree, class Key>
double fill(Tree& tree, const std::vector<Key>& keys, std::size_t threads) {
  std::latch start(static_cast<std::ptrdiff_t>(threads) + 1);
  std::vector<std::thread> pool;
  for (std::size_t t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      start.arrive_and_wait();
      for (std::size_t i = t; i < keys.size(); i += threads) tree.insert(keys[i]);
    });
  const auto t0 = clock_type::now();
  start.arrive_and_wait();
  for (auto& th : pool) th.join();
  return seconds_since(t0);
}

void memory(std::size_t n, int repeats) {
  const auto keys = random_poses(n, 1);
  const cknn::se3<> s{1.0, 100.0};
  std::vector<double> conc, single;
  for (int r = 0; r < repeats; ++r) {
    cknn::kd_tree<pose, cknn::se3<>> a{s};
    fill(a, keys, 2);
    conc.push_back(double(cknn::stats(a).bytes) / double(n));
    cknn::kd_tree<pose, cknn::se3<>, std::identity, cknn::single_thread> b{s};
    fill(b, keys, 1);
    single.push_back(double(cknn::stats(b).bytes) / double(n));
  }
  const double c = median(conc), si = median(single);
  std::printf("\n## Memory: bytes per stored value, %zu SE(3) keys (node memory from stats())\n\n",
              n);
  std::printf("| structure | bytes/value | ratio |\n|---|---|---|\n");
  std::printf("| concurrent, 2 threads | %.1f | %.3f |\n| single_thread, 1 thread | %.1f | 1 |\n",
              c, c / si, si);
}

void reclaim_cost(std::size_t n, int repeats) {
  const auto keys = random_poses(n, 2), queries = random_poses(20000, 3);
  cknn::kd_tree<pose, cknn::se3<>> tree{{1.0, 100.0}};
  fill(tree, keys, 2);
  std::vector<cknn::neighbor<pose, double>> out;
  const double knn = median_time(repeats, [&] {
    const auto t0 = clock_type::now();
    for (const pose& q : queries) tree.nearest(q, 16, out);
    return seconds_since(t0) / double(queries.size());
  });
  cknn::detail::reclaimer<> r;
  constexpr int guards = 10'000'000;
  const double guard = median_time(repeats, [&] {
    const auto t0 = clock_type::now();
    for (int i = 0; i < guards; ++i) const cknn::detail::reclaimer<>::guard g(r);
    return seconds_since(t0) / guards;
  });
  std::printf("\n## Reclamation cost on a 16-nearest SE(3) query (%zu keys)\n\n", n);
  std::printf("| 16-nearest query | reclaimer guard (enter + leave) | share |\n|---|---|---|\n");
  std::printf("| %.2f us | %.1f ns | %.2f %% |\n", knn * 1e6, guard * 1e9, 100 * guard / knn);
}

void lock_waits(std::size_t n) {
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Eigen::Vector3d> keys(n);
  for (auto& k : keys) k = {u(rng), u(rng), u(rng)};
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
  std::printf("\n## Lock waits: 2 threads inserting uniform R^3 keys (Lemma 4)\n\n");
  std::printf(
      "| tree size | inserts | waited | measured share | leaves L | Lemma 4: 1-((L-1)/L) "
      "|\n|---|---|---|---|---|---|\n");
  std::size_t from = 0, waits_before = 0;
  for (std::size_t to = 1000; from < n; to = std::min(n, to * 10)) {
    const std::vector<Eigen::Vector3d> part(keys.begin() + long(from), keys.begin() + long(to));
    fill(tree, part, 2);
    const cknn::tree_stats st = cknn::stats(tree);
    const std::size_t waited = st.lock_waits - waits_before;
    const double l = double(st.leaves);
    std::printf("| %zu-%zu | %zu | %zu | %.2e | %zu | %.2e |\n", from, to, to - from, waited,
                double(waited) / double(to - from), st.leaves, 1 - (l - 1) / l);
    waits_before = st.lock_waits;
    from = to;
  }
}

/// One row: median insert time of `keys` into a fresh tree (against `uniform_s`; 0 for the
/// uniform row itself), shape, and exactness of 20 queries. Returns the median time.
template <class Space, class Key>
double degenerate_row(const char* name, const Space& s, const std::vector<Key>& keys,
                      double uniform_s, int repeats) {
  cknn::tree_stats st;
  const double secs = median_time(repeats, [&] {
    cknn::kd_tree<Key, Space> tree{s};
    const double t = fill(tree, keys, 1);
    st = cknn::stats(tree);
    {  // exactness of a few queries against brute force
      cknn::linear<Key, Space, std::identity, cknn::single_thread> oracle{s};
      for (const Key& k : keys) oracle.insert(k);
      std::vector<cknn::neighbor<Key, double>> a, b;
      for (std::size_t i = 0; i < 20; ++i) {
        const Key& q = keys[(i * 7919) % keys.size()];
        tree.nearest(q, 16, a);
        oracle.nearest(q, 16, b);
        for (std::size_t j = 0; j < a.size(); ++j)
          if (a.size() != b.size() || a[j].distance != b[j].distance) {
            std::fprintf(stderr, "cknn-concurrency-bench: %s: query %zu differs from brute force\n",
                         name, i);
            std::exit(1);
          }
      }
    }
    return t;
  });
  std::printf("| %s | %.3f | %.2f | %zu | %.1f | %zu |\n", name, secs,
              uniform_s > 0 ? secs / uniform_s : 1.0, st.depth,
              double(st.bytes) / double(st.values), st.rebuilds);
  return secs;
}

void degenerate(std::size_t n, int repeats) {
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<Eigen::Vector3d> uniform(n), same(n, Eigen::Vector3d(1, 2, 3)), line(n), sorted,
      line_sorted;
  for (auto& k : uniform) k = {u(rng), u(rng), u(rng)};
  for (auto& k : line) {
    const double t = u(rng);
    k = {t, 2 * t, -t};
  }
  sorted = uniform;
  std::sort(sorted.begin(), sorted.end(),
            [](const auto& a, const auto& b) { return a.x() < b.x(); });
  line_sorted = line;
  std::sort(line_sorted.begin(), line_sorted.end(),
            [](const auto& a, const auto& b) { return a.x() < b.x(); });
  const Eigen::Quaterniond q = random_rotation(rng);
  Eigen::Quaterniond nq = q;
  nq.coeffs() = -q.coeffs();
  std::vector<pose> uniform_poses = random_poses(n, 6), flips(n);
  for (std::size_t i = 0; i < n; ++i) flips[i] = {Eigen::Vector3d(1, 1, 1), i % 2 ? q : nq};

  std::printf("\n## Degenerate data, %zu keys, 1 thread (limit: 3x the uniform time)\n\n", n);
  std::printf(
      "| data | insert s | x uniform | depth | bytes/value | rebuilds "
      "|\n|---|---|---|---|---|---|\n");
  const cknn::l2<3> r3;
  const cknn::se3<> se3{1.0, 100.0};
  const double base = degenerate_row("R^3 uniform", r3, uniform, 0, repeats);
  degenerate_row("R^3 identical", r3, same, base, repeats);
  degenerate_row("R^3 on a line", r3, line, base, repeats);
  degenerate_row("R^3 sorted by x", r3, sorted, base, repeats);
  degenerate_row("R^3 line, sorted", r3, line_sorted, base, repeats);
  const double base_se3 = degenerate_row("SE(3) uniform", se3, uniform_poses, 0, repeats);
  degenerate_row("SE(3) one rotation as q, -q", se3, flips, base_se3, repeats);
}

std::size_t parse(const char* text) {
  char* end = nullptr;
  const unsigned long long v = std::strtoull(text, &end, 10);
  if (!end || *end || v == 0) {
    std::fprintf(stderr, "cknn-concurrency-bench: '%s' is not a positive integer\n", text);
    std::exit(2);
  }
  return static_cast<std::size_t>(v);
}

}  // namespace

int main(int argc, char** argv) {
  std::size_t n = 1'000'000;
  int repeats = 3;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "--values") && i + 1 < argc)
      n = parse(argv[++i]);
    else if (!std::strcmp(argv[i], "--repeats") && i + 1 < argc)
      repeats = int(parse(argv[++i]));
    else if (!std::strcmp(argv[i], "--quick"))
      n = 20'000, repeats = 1;
    else {
      std::fprintf(stderr, "usage: cknn-concurrency-bench [--values N] [--repeats R] [--quick]\n");
      return 2;
    }
  }
  std::printf(
      "# cknn-concurrency-bench: %zu values, median of %d, %u hardware threads, compiler %s\n", n,
      repeats, std::thread::hardware_concurrency(), __VERSION__);
  memory(n, repeats);
  reclaim_cost(n, repeats);
  lock_waits(n);
  degenerate(n, repeats);
  return 0;
}
