#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/churn.hpp -- the churn workload (`--workloads churn`): erase and insert for many windows,
// then compare the churned structure with a fresh one holding the same values.
//
// Two patterns: an R^3 sliding window (erase the oldest key; new keys advance along x, a robot's
// local map) and SE(3) random churn (erase a random live key, insert a uniform one; a planner
// pruning its tree). n live values; a window is n erase+insert steps. After 1, 5, 10, 20 and 40
// windows (fewer at large n, to bound the key memory), the run builds a fresh structure from the
// live values and measures both, interleaved in the same process: bytes per live value, 1- and
// 16-nearest query time, and erase+insert time against the insert time into the fresh structure.
// Threads: 1 (one thread churns), 2q (one churns, one queries the whole time), 2c (two churn).
// Every 8th compared query is also checked against brute force over the live values. Each
// (structure, pattern, size, threads) run stops once it has taken opt.churn_budget_s (the
// checkpoint it was in is then not reported); the peers, behind one lock, run the 2-thread modes
// at n <= 10^4 only. Rows go into results.csv with workload churn-r3-window / churn-se3-random
// and ops named "<threads>/w<windows>/<what>", and, each flushed as soon as it is measured, into
// churn.csv in the output folder (so a run cut short keeps them); progress goes to stderr;
// scripts/plot_churn.py draws them.
// Thread contract: called from main only.
#include "harness.hpp"
#include "report.hpp"

namespace cknn_bench {

void run_churn(const options& opt, results& res, const environment& env);

}  // namespace cknn_bench
