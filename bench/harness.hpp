#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/harness.hpp -- runs one structure on one workload, size and thread count; times it and
// checks its answers against the brute-force oracle.
//
// A run builds a fresh structure from the first n keys (threads insert interleaved ids), then
// times 1-nearest, k-nearest (k = 16) and radius queries (the oracle's radius, ~16 results) from
// all threads at once, each op until its query list or its time budget runs out. Times are per
// thread: "ns per op" is the sum of the threads' busy time over the ops they did (what one op
// costs a caller, lock waits included); throughput is ops over wall time. A run repeats `repeats`
// times on fresh structures; rows keep min / median / max. The planner-like loop instead runs, per
// step, insert(key) then a 1-nearest and a k-nearest with k = ceil(e (1 + 1/d) ln size) from a
// fresh sample. After each build (and after each loop) the structure answers the oracle's sample
// queries; any difference from brute force is recorded as an error.
// A static index is built by one build(n, threads) call; a "build" row is that call's wall time
// over n. One that answers batches (cknn-bulk, nanoflann-static, flann-static) also times one batch
// of the first batch_queries query keys per op ("batch-*" rows: the call's wall time over the
// queries) and answers the oracle's queries as a batch. cknn-concurrent with one thread also times
// approximate k-nearest queries ("nearest-eps*", "knn-eps*"): their speed-up over eps = 0 timed in
// the same repeat, their recall, and the (1 + eps) bound of every checked answer (a violation is a
// mismatch). Thread contract: one run at a time; a run starts and joins its own threads.
#include <malloc.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <latch>
#include <limits>
#include <memory>
#include <numbers>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "adapters.hpp"
#include "timing.hpp"
#include "workloads.hpp"

namespace cknn_bench {

inline constexpr std::size_t k_query = 16;

struct options {
  bool quick = false;
  std::vector<std::size_t> sizes, threads;
  std::vector<std::string> workloads{"r3", "so3", "se3", "planner", "se3-unit", "planner-unit"};
  std::vector<std::string> structures;  // empty: all
  std::uint64_t seed = 20260612;
  std::size_t repeats = 3;                 // for sizes below big_size
  std::size_t big_size = 1000000;          // sizes >= this run once
  std::size_t planner_max = 100000;        // the planner-like loop stops at this size, runs it once
  std::size_t linear_planner_max = 10000;  // cknn-linear's planner loop is O(n^2)
  std::size_t query_pool = 10000;          // distinct query keys per static workload
  std::size_t batch_queries = 10000;       // queries per timed batch (the first query keys)
  std::size_t samples = 32;                // oracle queries checked per run
  double budget_ms = 100;                  // per op and repeat, per thread
  double churn_budget_s = 120;             // per churn run: structure, pattern, size and threads
  std::size_t churn_batch = 1;  // churn: values erased per erase call (a range erase above 1)
  std::vector<std::size_t> churn_windows{
      1, 5, 10, 20, 40};  // churn: compare with a fresh structure after these (quick: 1, 2)
  std::string out_dir = "bench-out";
  bool wants(const std::string& structure) const {
    return structures.empty() ||
           std::find(structures.begin(), structures.end(), structure) != structures.end();
  }
  bool wants_workload(const std::string& w) const {
    return std::find(workloads.begin(), workloads.end(), w) != workloads.end();
  }
  std::size_t repeats_for(std::size_t n) const { return n >= big_size ? 1 : repeats; }
  std::vector<std::size_t> planner_sizes() const {
    std::vector<std::size_t> p;
    for (std::size_t n : sizes)
      if (n <= planner_max) p.push_back(n);
    return p;
  }
};

/// Memory and shape of a structure once built: the heap's growth per value (the bench's measure)
/// and what the structure reports of itself (shape_info), NaN where it reports nothing.
struct memory_shape {
  double bytes_per_value = 0;
  double structure_bytes_per_value = std::numeric_limits<double>::quiet_NaN();
  double depth = std::numeric_limits<double>::quiet_NaN();
  double mean_leaf_fill = std::numeric_limits<double>::quiet_NaN();
};

/// Key distances and region bounds evaluated per query, over the oracle's queries.
struct visit_counts {
  double keys = 0, bounds = 0;
};

/// An approximate k-nearest row: eps, time at eps = 0 over time at eps (median over the repeats
/// that timed both), and recall (mean over the checked queries of the share of the true k nearest
/// returned).
struct approximation {
  double eps = 0;
  std::optional<double> speedup;
  double recall = 0;
};

/// One CSV row: a structure on a workload, size and thread count, for one operation. The optional
/// groups hold what this row's run measured and are empty otherwise.
struct row {
  std::string structure, workload, op, locking;
  std::size_t size = 0, threads = 0, ops = 0, repeats = 0, k = 0;
  double ns_min = 0, ns_median = 0, ns_max = 0;  // per op, per thread (lock waits included)
  double throughput = 0;                         // ops per second of wall time (median repeat)
  std::size_t checked = 0, errors = 0;           // oracle queries compared, mismatches
  std::optional<double> lock_wait_share;         // of busy time (median), behind the bench's lock
  std::optional<double> radius;                  // radius queries
  std::optional<memory_shape> memory;            // rows of a build, a loop or a churned structure
  std::optional<visit_counts> visits;            // counts_visits structures, one thread
  // k-nearest rows of those, the floor: what any exact k-nearest search over the same tree must
  // evaluate, that is, what a radius search just inside the k-th distance evaluates (every key of
  // every leaf whose region meets that open ball, and the bounds on the way to them)
  std::optional<visit_counts> knn_floor;
  std::optional<approximation> approx;  // approximate k-nearest rows
};

/// The memory group of a row: heap growth `heap_bytes` and the structure's own report `shape`,
/// each over `values`.
inline memory_shape per_value(double heap_bytes, const shape_info& shape, double values) {
  return {heap_bytes / values, shape.bytes / values, shape.depth, shape.mean_leaf_fill};
}

struct results {
  std::vector<row> rows;
  std::vector<std::string> errors;  // one line per mismatch (first few per run)
  double seconds = 0;
};

/// How a structure synchronises, for the CSV and the plots' line styles.
enum class locking { concurrent, library_lock, bench_lock, none, static_index };
inline const char* locking_name(locking l) {
  switch (l) {
    case locking::concurrent:
      return "concurrent";
    case locking::library_lock:
      return "locked (library)";
    case locking::bench_lock:
      return "locked (bench rwlock)";
    case locking::none:
      return "single thread";
    case locking::static_index:
      return "static, read-only";
  }
  return "";
}

// ---- measuring ----------------------------------------------------------------------------------

/// Bytes the allocator has handed out and not taken back (every arena).
inline double heap_in_use() {
  const struct mallinfo2 m = mallinfo2();
  return double(m.uordblks + m.hblkhd);
}

struct phase {
  double busy_ns = 0;  // sum over threads
  double wall_ns = 0;
  std::size_t ops = 0;
  double wait_ns = 0;
  double ns_per_op() const { return ops ? busy_ns / double(ops) : 0; }
  double throughput() const { return wall_ns > 0 ? double(ops) / (wall_ns * 1e-9) : 0; }
};

/// Runs body(i) for i = t, t + T, ... < count on T threads; a thread stops early once budget_ns
/// of its time has passed (checked every 8 ops; +inf: never).
template <class Body>
phase run_threads(std::size_t threads, std::size_t count, double budget_ns, Body body) {
  std::vector<double> busy(threads, 0);
  std::vector<std::size_t> done(threads, 0);
  std::latch start(static_cast<std::ptrdiff_t>(threads + 1));
  std::vector<std::jthread> pool;
  for (std::size_t t = 0; t < threads; ++t)
    pool.emplace_back([&, t] {
      start.arrive_and_wait();
      const auto t0 = clock_type::now();
      std::size_t n = 0;
      for (std::size_t i = t; i < count; i += threads) {
        body(i);
        ++n;
        if ((n & 7) == 0 && ns_since(t0) > budget_ns) break;
      }
      busy[t] = ns_since(t0);
      done[t] = n;
    });
  start.arrive_and_wait();
  const auto w0 = clock_type::now();
  for (auto& th : pool) th.join();
  phase p;
  p.wall_ns = ns_since(w0);
  for (std::size_t t = 0; t < threads; ++t) p.busy_ns += busy[t], p.ops += done[t];
  return p;
}

// ---- checking against the oracle ----------------------------------------------------------------

inline bool close(double a, double b) {
  return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(b));
}

/// The true distances of an answer's ids to query q, ascending, into d; returns "" when every id
/// was inserted, appears once and carries its true distance (where it reports one).
template <class W>
std::string true_distances(const W& w, id_t q, std::size_t n, const std::vector<hit>& got,
                           std::vector<double>& d) {
  std::vector<id_t> seen;
  d.clear();
  for (const hit& h : got) {
    if (h.id >= n) return "returned id " + std::to_string(h.id) + ", which was never inserted";
    const double true_d = w.distance(h.id, q);
    if (!std::isnan(h.distance) && !close(h.distance, true_d))
      return "reported distance " + std::to_string(h.distance) + " for id " + std::to_string(h.id) +
             ", true distance " + std::to_string(true_d);
    d.push_back(true_d);
    seen.push_back(h.id);
  }
  std::sort(seen.begin(), seen.end());
  if (std::adjacent_find(seen.begin(), seen.end()) != seen.end()) return "returned an id twice";
  std::sort(d.begin(), d.end());
  return "";
}

/// Compares one answer (ids) with the oracle's distances; returns "" when they agree.
template <class W>
std::string compare(const W& w, id_t q, std::size_t n, const std::vector<hit>& got,
                    const std::vector<double>& want, double radius) {
  std::vector<double> d;
  if (std::string why = true_distances(w, q, n, got, d); !why.empty()) return why;
  std::vector<double> expect = want;
  if (std::isfinite(radius)) {  // keys within rounding of the radius may fall either way
    const double slack = 1e-9 * std::max(1.0, radius);
    for (double x : d)
      if (x > radius + slack)
        return "returned distance " + std::to_string(x) + " beyond the radius";
    auto inside = [&](std::vector<double>& v) {
      std::erase_if(v, [&](double x) { return x >= radius - slack; });
    };
    inside(d), inside(expect);
  }
  if (d.size() != expect.size())
    return "returned " + std::to_string(d.size()) + " results, brute force finds " +
           std::to_string(expect.size());
  for (std::size_t i = 0; i < d.size(); ++i)
    if (!close(d[i], expect[i]))
      return "result " + std::to_string(i) + " at distance " + std::to_string(d[i]) +
             ", brute force " + std::to_string(expect[i]);
  return "";
}

/// Checks one approximate k-nearest answer against the oracle's k smallest distances `want`: as
/// many results, the i-th (ascending) within (1 + eps) of the true i-th distance. Returns "" when
/// it holds; `recall` gets the share of results within the true k-th distance (ties count as
/// found).
template <class W>
std::string compare_approx(const W& w, id_t q, std::size_t n, const std::vector<hit>& got,
                           const std::vector<double>& want, double eps, double& recall) {
  std::vector<double> d;
  recall = 0;
  if (std::string why = true_distances(w, q, n, got, d); !why.empty()) return why;
  if (d.size() != want.size())
    return "returned " + std::to_string(d.size()) + " results, brute force finds " +
           std::to_string(want.size());
  std::size_t found = 0;
  for (std::size_t i = 0; i < d.size(); ++i) {
    const double bound = (1 + eps) * want[i];
    if (d[i] > bound + 1e-9 * std::max(1.0, bound))
      return "result " + std::to_string(i) + " at distance " + std::to_string(d[i]) +
             ", beyond (1 + " + std::to_string(eps) + ") x the true " + std::to_string(want[i]);
    if (d[i] <= want.back() || close(d[i], want.back())) ++found;
  }
  recall = want.empty() ? 1 : double(found) / double(want.size());
  return "";
}

/// Asks structure s every oracle query (1-nearest, k-nearest, radius); returns mismatches.
template <class W, class A>
std::vector<std::string> check(const W& w, const A& s, const oracle& o) {
  std::vector<std::string> bad;
  std::vector<hit> out;
  const double inf = std::numeric_limits<double>::infinity();
  for (const oracle_answer& a : o.answers) {
    auto note = [&](const char* op, const std::string& why) {
      if (!why.empty())
        bad.push_back(std::string(op) + " query " + std::to_string(a.query) + ": " + why);
    };
    s.nearest(a.query, out);
    note("1-nearest", compare(w, a.query, o.n, out, {a.nearest}, inf));
    s.nearest_k(a.query, o.k, out);
    note("k-nearest", compare(w, a.query, o.n, out, a.k_nearest, inf));
    s.within(a.query, o.radius, out);
    note("radius", compare(w, a.query, o.n, out, a.within, o.radius));
  }
  return bad;
}

// ---- runs ---------------------------------------------------------------------------------------

struct run_context {
  const options& opt;
  results& res;
  std::string workload;
};

/// Aggregates repeats of one op into a row.
inline row make_row(const std::string& structure, const std::string& workload,
                    const std::string& op, locking l, std::size_t n, std::size_t threads,
                    const std::vector<phase>& reps, bool lock_counted) {
  row r;
  r.structure = structure, r.workload = workload, r.op = op, r.locking = locking_name(l);
  r.size = n, r.threads = threads, r.repeats = reps.size();
  std::vector<double> ns, tp, share;
  for (const phase& p : reps) {
    ns.push_back(p.ns_per_op()), tp.push_back(p.throughput());
    share.push_back(p.busy_ns > 0 ? p.wait_ns / p.busy_ns : 0);
    r.ops += p.ops;
  }
  r.ns_min = *std::min_element(ns.begin(), ns.end());
  r.ns_max = *std::max_element(ns.begin(), ns.end());
  r.ns_median = median_of(ns);
  r.throughput = median_of(tp);
  if (lock_counted) r.lock_wait_share = median_of(share);
  return r;
}

inline void record_errors(run_context& ctx, const std::string& what,
                          const std::vector<std::string>& bad) {
  for (std::size_t i = 0; i < bad.size() && i < 5; ++i)
    ctx.res.errors.push_back(what + ": " + bad[i]);
  if (bad.size() > 5)
    ctx.res.errors.push_back(what + ": ... " + std::to_string(bad.size() - 5) + " more");
}

/// Key distances and region bounds per query of Counted (a structure on a counting space, built
/// from the first n keys) over the oracle's queries, for nearest, knn and
/// radius, and the knn floor: a radius search at the largest distance below each query's k-th
/// nearest, which enters exactly the leaves whose regions meet the open k-nearest ball. No exact
/// k-nearest search over this tree can skip those leaves' keys, so the floor shows how much of the
/// knn count the search order could still save and how much the regions (and the leaf size) decide.
template <class Counted, class W>
std::array<visit_counts, 4> count_visits(const W& w, const oracle& o, std::size_t n) {
  using counts = typename counting_space<typename W::space_type>::counts;
  Counted s(w, n);
  for (std::size_t i = 0; i < n; ++i) s.insert(static_cast<id_t>(i));
  std::array<visit_counts, 4> per_query{};
  std::vector<hit> out;
  auto& tally = counting_space<typename W::space_type>::tally();
  for (int op = 0; op < 4; ++op) {
    tally = counts{};
    for (const oracle_answer& a : o.answers) {
      if (op == 0)
        s.nearest(a.query, out);
      else if (op == 1)
        s.nearest_k(a.query, k_query, out);
      else if (op == 2)
        s.within(a.query, o.radius, out);
      else if (!a.k_nearest.empty())
        s.within(a.query, std::nextafter(a.k_nearest.back(), 0.0), out);
    }
    const double q = double(std::max<std::size_t>(o.answers.size(), 1));
    per_query[std::size_t(op)] = {double(tally.keys) / q, double(tally.bounds) / q};
  }
  return per_query;
}

/// The approximation factors of the approximate k-nearest rows, with their names in op names.
inline constexpr std::array<std::pair<double, const char*>, 3> approx_eps{
    {{0.1, "0.1"}, {0.5, "0.5"}, {1.0, "1"}}};
/// k of the approximate rows (and of the batch k-nearest rows): 1 and k_query.
inline constexpr std::array<std::size_t, 2> approx_k{1, k_query};

/// Times one call of f (a build or a batch of `ops` operations): busy time = wall time.
template <class F>
phase time_call(std::size_t ops, F&& f) {
  const auto t0 = clock_type::now();
  f();
  phase p;
  p.busy_ns = p.wall_ns = ns_since(t0), p.ops = ops;
  return p;
}

/// Asks s the oracle's queries (those numbered contiguously from the first) as batches of
/// 1-nearest, k-nearest and radius queries on `threads` threads; returns mismatches.
template <class W, class A>
std::vector<std::string> check_batches(const W& w, A& s, const oracle& o, std::size_t threads) {
  std::vector<std::string> bad;
  if (o.answers.empty()) return bad;
  const id_t first = o.answers.front().query;
  std::size_t count = 0;
  while (count < o.answers.size() && o.answers[count].query == first + count) ++count;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<hit> out;
  for (int op = 0; op < 3; ++op) {
    if (op < 2)
      s.batch_k(first, count, approx_k[std::size_t(op)], threads);
    else
      s.batch_r(first, count, o.radius, threads);
    for (std::size_t i = 0; i < count; ++i) {
      const oracle_answer& a = o.answers[i];
      s.batch_hits(i, out);
      const std::string why = op == 0   ? compare(w, a.query, o.n, out, {a.nearest}, inf)
                              : op == 1 ? compare(w, a.query, o.n, out, a.k_nearest, inf)
                                        : compare(w, a.query, o.n, out, a.within, o.radius);
      if (!why.empty())
        bad.push_back(std::string(op == 0   ? "batch 1-nearest"
                                  : op == 1 ? "batch k-nearest"
                                            : "batch radius") +
                      " query " + std::to_string(a.query) + ": " + why);
    }
  }
  return bad;
}

/// Builds A from the first n keys and times the three queries; appends four rows (insert or
/// build, nearest, knn, radius), three batch rows where A answers batches, and, with one thread,
/// the approximate k-nearest rows where A approximates and the visits per query where A counts
/// them.
template <adapter A, class W>
void run_static(run_context& ctx, const std::string& name, locking l, const W& w, const oracle& o,
                std::size_t n, std::size_t threads) {
  const options& opt = ctx.opt;
  const bool counted = l == locking::bench_lock;
  bool batch_here = false;
  if constexpr (answers_batches<A>) batch_here = A::batch_parallel || threads == 1;
  const bool approx_here = approximates<A> && threads == 1;
  std::vector<phase> build_p, near_p, knn_p, radius_p;
  std::array<std::vector<phase>, 3> batch_p;  // 1-nearest, k-nearest, radius
  // [k index][0: eps = 0, 1 + i: approx_eps[i]]
  std::array<std::array<std::vector<phase>, approx_eps.size() + 1>, approx_k.size()> approx_p;
  std::array<std::array<double, approx_eps.size() + 1>, approx_k.size()> recall{};
  shape_info shape;
  double heap_bytes = 0;  // the heap's growth while the last repeat built its structure
  std::size_t checked = 0, errors = 0;
  const double budget = opt.budget_ms * 1e6;
  for (std::size_t rep = 0; rep < opt.repeats_for(n); ++rep) {
    const double heap0 = heap_in_use();
    auto s = std::make_unique<A>(w, n);
    if constexpr (A::inserts) {
      build_p.push_back(run_threads(threads, n, std::numeric_limits<double>::infinity(),
                                    [&](std::size_t i) { s->insert(static_cast<id_t>(i)); }));
      build_p.back().wait_ns = double(s->lock_wait_ns());
    } else {
      build_p.push_back(time_call(n, [&] { s->build(n, threads); }));
    }
    heap_bytes = heap_in_use() - heap0;
    shape = s->shape();
    if (rep == 0) {
      const auto bad = check(w, *s, o);
      checked += o.answers.size() * 3, errors += bad.size();
      record_errors(ctx,
                    name + " " + ctx.workload + " n=" + std::to_string(n) +
                        " threads=" + std::to_string(threads),
                    bad);
    }
    auto time_queries = [&](auto&& op) {
      const double w0 = double(s->lock_wait_ns());
      phase p = run_threads(threads, w.queries, budget, [&](std::size_t i) {
        thread_local std::vector<hit> out;  // one per worker thread, its capacity reused
        op(w.query(i), out);
      });
      p.wait_ns = double(s->lock_wait_ns()) - w0;
      return p;
    };
    near_p.push_back(time_queries([&](id_t q, std::vector<hit>& out) { s->nearest(q, out); }));
    knn_p.push_back(
        time_queries([&](id_t q, std::vector<hit>& out) { s->nearest_k(q, k_query, out); }));
    radius_p.push_back(
        time_queries([&](id_t q, std::vector<hit>& out) { s->within(q, o.radius, out); }));
    if constexpr (answers_batches<A>) {
      if (batch_here) {
        const id_t first = w.query(0);
        const std::size_t count = std::min(w.queries, opt.batch_queries);
        for (std::size_t i = 0; i < approx_k.size(); ++i)
          batch_p[i].push_back(
              time_call(count, [&] { s->batch_k(first, count, approx_k[i], threads); }));
        batch_p[2].push_back(
            time_call(count, [&] { s->batch_r(first, count, o.radius, threads); }));
        if (rep == 0) {
          const auto bad = check_batches(w, *s, o, threads);
          checked += o.answers.size() * 3, errors += bad.size();
          record_errors(ctx,
                        name + " " + ctx.workload + " batch n=" + std::to_string(n) +
                            " threads=" + std::to_string(threads),
                        bad);
        }
      }
    }
    if constexpr (approximates<A>) {
      if (approx_here) {
        for (std::size_t ki = 0; ki < approx_k.size(); ++ki)
          for (std::size_t ei = 0; ei <= approx_eps.size(); ++ei) {
            const std::size_t k = approx_k[ki];
            const double eps = ei == 0 ? 0.0 : approx_eps[ei - 1].first;
            approx_p[ki][ei].push_back(time_queries(
                [&](id_t q, std::vector<hit>& out) { s->nearest_k_approx(q, k, eps, out); }));
            if (rep != 0) continue;
            std::vector<std::string> bad;
            std::vector<hit> out;
            double sum = 0;
            for (const oracle_answer& a : o.answers) {
              s->nearest_k_approx(a.query, k, eps, out);
              double r = 0;
              const std::string why =
                  compare_approx(w, a.query, o.n, out,
                                 k == 1 ? std::vector<double>{a.nearest} : a.k_nearest, eps, r);
              if (!why.empty())
                bad.push_back(std::to_string(k) + "-nearest, eps " + std::to_string(eps) +
                              ", query " + std::to_string(a.query) + ": " + why);
              sum += r;
            }
            recall[ki][ei] = o.answers.empty() ? 1 : sum / double(o.answers.size());
            checked += o.answers.size(), errors += bad.size();
            record_errors(ctx, name + " " + ctx.workload + " approximate n=" + std::to_string(n),
                          bad);
          }
      }
    }
  }
  auto add = [&](const std::string& op, const std::vector<phase>& reps, bool lock) {
    row r = make_row(name, ctx.workload, op, l, n, threads, reps, lock && counted);
    r.memory = per_value(heap_bytes, shape, double(n));
    r.checked = checked, r.errors = errors;
    if (op == "knn" || op == "batch-knn") r.k = k_query;
    if (op == "radius" || op == "batch-radius") r.radius = o.radius;
    ctx.res.rows.push_back(r);
  };
  add(A::inserts ? "insert" : "build", build_p, A::inserts);
  add("nearest", near_p, true);
  add("knn", knn_p, true);
  add("radius", radius_p, true);
  if constexpr (counts_visits<A>) {
    if (threads == 1) {
      const auto visits = count_visits<typename A::counted>(w, o, n);
      row* nearest = &ctx.res.rows[ctx.res.rows.size() - 3];  // then knn and radius
      for (std::size_t i = 0; i < 3; ++i) nearest[i].visits = visits[i];
      ctx.res.rows[ctx.res.rows.size() - 2].knn_floor = visits[3];
    }
  }
  if (batch_here) {
    add("batch-nearest", batch_p[0], false);
    add("batch-knn", batch_p[1], false);
    add("batch-radius", batch_p[2], false);
  }
  if (approx_here)
    for (std::size_t ki = 0; ki < approx_k.size(); ++ki)
      for (std::size_t ei = 1; ei <= approx_eps.size(); ++ei) {
        add(std::string(approx_k[ki] == 1 ? "nearest" : "knn") + "-eps" + approx_eps[ei - 1].second,
            approx_p[ki][ei], false);
        row& r = ctx.res.rows.back();
        r.k = approx_k[ki];
        approximation& a = r.approx.emplace();
        a.eps = approx_eps[ei - 1].first, a.recall = recall[ki][ei];
        std::vector<double> up;
        for (std::size_t rep = 0; rep < approx_p[ki][ei].size(); ++rep) {
          const double exact = approx_p[ki][0][rep].ns_per_op(),
                       approx = approx_p[ki][ei][rep].ns_per_op();
          if (approx > 0) up.push_back(exact / approx);
        }
        if (!up.empty()) a.speedup = median_of(up);
      }
}

/// k of the planner-like loop: ceil(e (1 + 1/d) ln size), at least 1 (RRT*'s k-nearest).
inline std::size_t planner_k(std::size_t size, int d) {
  const double k =
      std::ceil(std::numbers::e * (1 + 1.0 / d) * std::log(double(std::max<std::size_t>(size, 1))));
  return std::max<std::size_t>(1, static_cast<std::size_t>(k));
}

/// The planner-like loop from empty to n values: step i inserts key i, then runs a 1-nearest and a
/// k-nearest from sample i (a query key). One row, op "step".
template <adapter A, class W>
void run_planner(run_context& ctx, const std::string& name, locking l, const W& w, const oracle& o,
                 std::size_t n, std::size_t threads) {
  const options& opt = ctx.opt;
  std::vector<phase> reps;
  std::size_t checked = 0, errors = 0;
  double heap_bytes = 0;  // the heap's growth while the last repeat built its structure
  shape_info shape;
  const std::size_t repeats = n >= opt.planner_max ? 1 : opt.repeats_for(n);
  for (std::size_t rep = 0; rep < repeats; ++rep) {
    const double heap0 = heap_in_use();
    auto s = std::make_unique<A>(w, n);
    phase p = run_threads(threads, n, std::numeric_limits<double>::infinity(), [&](std::size_t i) {
      thread_local std::vector<hit> out;
      const id_t sample = w.query(i);
      s->insert(static_cast<id_t>(i));
      s->nearest(sample, out);
      s->nearest_k(sample, planner_k(i + 1, W::keys_type::dimension), out);
    });
    p.wait_ns = double(s->lock_wait_ns());
    reps.push_back(p);
    heap_bytes = heap_in_use() - heap0;
    shape = s->shape();
    if (rep == 0) {
      const auto bad = check(w, *s, o);
      checked += o.answers.size() * 3, errors += bad.size();
      record_errors(
          ctx, name + " planner n=" + std::to_string(n) + " threads=" + std::to_string(threads),
          bad);
    }
  }
  row r = make_row(name, ctx.workload, "step", l, n, threads, reps, l == locking::bench_lock);
  r.k = planner_k(n, W::keys_type::dimension);
  r.memory = per_value(heap_bytes, shape, double(n));
  r.checked = checked, r.errors = errors;
  ctx.res.rows.push_back(r);
}

}  // namespace cknn_bench
