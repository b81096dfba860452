#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/suite.hpp -- which structures run on which workload, and the per-workload entry points.
//
// Each workload has its own translation unit (bench_r3.cpp, bench_so3.cpp, bench_se3.cpp) so that
// the three instantiations of every adapter compile in parallel. `run_suite` is the shared loop:
// for every size, build the oracle once, then run every structure at every thread count.
// Thread contract: called from main only.
#include <cstddef>
#include <cstdio>
#include <limits>
#include <string>

#include "harness.hpp"
#include "peers.hpp"
#if CKNN_BENCH_HAVE_NIGH
#include "nigh_peer.hpp"
#endif

namespace cknn_bench {

void run_r3(const options& opt, results& res);
void run_so3(const options& opt, results& res);
void run_se3(const options& opt, results& res);

/// Size limits of the slow structures (linear scans are O(n) per query, O(n^2) per planner loop).
struct caps {
  static constexpr std::size_t linear_static = 1000000;
  static constexpr std::size_t ompl_linear_static = 100000;
  static constexpr std::size_t ompl_linear_planner = 1000;
};

/// Runs A on one size and thread count if the options and A's thread safety allow it.
template <adapter A, class W>
void maybe_run(run_context& ctx, const std::string& name, locking l, const W& w, const oracle& o,
               std::size_t n, std::size_t threads, bool planner,
               std::size_t max_n = std::numeric_limits<std::size_t>::max()) {
  if (!ctx.opt.wants(name) || n > max_n) return;
  if (!A::thread_safe && threads > 1) return;
  const auto t0 = clock_type::now();
  bool ran = false;
  if constexpr (A::inserts) {
    if (planner) run_planner<A>(ctx, name, l, w, o, n, threads), ran = true;
  }
  if (!ran) run_static<A>(ctx, name, l, w, o, n, threads);
  std::fprintf(stderr, "  %-20s %-8s n=%-8zu threads=%zu  %7.2f s\n", name.c_str(),
               ctx.workload.c_str(), n, threads, ns_since(t0) * 1e-9);
}

/// Structures that every workload has (cknn, the bulk-built cknn tree on static workloads, the
/// lock-free baseline, OMPL, and nigh where its source was found). The rwlocked cknn
/// tree runs only with several threads: with one it is cknn-single_thread plus a free lock.
template <class W>
void run_common(run_context& ctx, const W& w, const oracle& o, std::size_t n, std::size_t threads,
                bool planner) {
  const std::size_t lin = planner ? ctx.opt.linear_planner_max : caps::linear_static;
  const std::size_t olin = planner ? caps::ompl_linear_planner : caps::ompl_linear_static;
  maybe_run<cknn_reference<W>>(ctx, "cknn-concurrent", locking::concurrent, w, o, n, threads,
                               planner);
  maybe_run<cknn_tree<W, cknn::locked>>(ctx, "cknn-locked", locking::library_lock, w, o, n, threads,
                                        planner);
  maybe_run<cknn_tree<W, cknn::single_thread>>(ctx, "cknn-single_thread", locking::none, w, o, n,
                                               threads, planner);
  // The same tree with the paper's leaves of 8 instead of the default 32 (a template parameter).
  maybe_run<cknn_reference<W, 8>>(ctx, "cknn-concurrent-leaf8", locking::concurrent, w, o, n,
                                  threads, planner);
  // The same concurrent tree built by one insert(range, threads) into the empty tree; also batches.
  if (!planner)
    maybe_run<cknn_bulk<W>>(ctx, "cknn-bulk", locking::concurrent, w, o, n, threads, planner);
  if (threads > 1)
    maybe_run<rw_locked<cknn_tree<W, cknn::single_thread>>>(ctx, "cknn-rwlock", locking::bench_lock,
                                                            w, o, n, threads, planner);
  maybe_run<rw_locked<cknn_linear<W, cknn::single_thread>>>(ctx, "cknn-linear", locking::bench_lock,
                                                            w, o, n, threads, planner, lin);
  maybe_run<lockfree_adapter<W>>(ctx, "lockfree-kd", locking::concurrent, w, o, n, threads,
                                 planner);
  maybe_run<rw_locked<ompl_gnat<W>>>(ctx, "ompl-gnat", locking::bench_lock, w, o, n, threads,
                                     planner);
#if CKNN_BENCH_HAVE_NIGH
  maybe_run<nigh_concurrent<W>>(ctx, "nigh-concurrent", locking::concurrent, w, o, n, threads,
                                planner);
  maybe_run<nigh_locked<W>>(ctx, "nigh-locked", locking::library_lock, w, o, n, threads, planner);
  maybe_run<nigh_single_thread<W>>(ctx, "nigh-nothreadsafety", locking::none, w, o, n, threads,
                                   planner);
#endif
  maybe_run<rw_locked<ompl_linear<W>>>(ctx, "ompl-linear", locking::bench_lock, w, o, n, threads,
                                       planner, olin);
}

/// The loop over sizes and thread counts; `extra` adds workload-specific structures.
template <class W, class Extra>
void run_suite(const options& opt, results& res, const std::string& name, const W& w, bool planner,
               Extra extra) {
  run_context ctx{opt, res, name};
  for (std::size_t n : opt.sizes) {
    if (n > w.data) continue;
    std::fprintf(stderr, "%s n=%zu: oracle\n", name.c_str(), n);
    const oracle o = make_oracle(w, n, opt.samples, k_query);
    for (std::size_t t : opt.threads) {
      run_common(ctx, w, o, n, t, planner);
      extra(ctx, o, n, t);
    }
  }
}

}  // namespace cknn_bench
