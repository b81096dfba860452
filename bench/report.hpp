#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/report.hpp -- what a run leaves in its output folder: results.csv, summary.md, and the
// environment every number was measured in (compiler, flags, CPU, seed, command line).
// Thread contract: called from main only.
#include <ostream>
#include <string>

#include "harness.hpp"

namespace cknn_bench {

struct environment {
  std::string command, date, compiler, flags, cpu, mode;
  unsigned hardware_threads = 0;
  std::uint64_t seed = 0;
};

environment describe(const options& opt, const std::string& command);
/// One row per structure x workload x size x threads x op; '#' lines first hold the environment.
void write_csv(const std::string& path, const environment& env, const results& res);
/// The '#' lines and the column names of results.csv, then single rows in its format (for files
/// that are written row by row, e.g. the churn workload's).
void write_csv_header(std::ostream& out, const environment& env);
void write_csv_row(std::ostream& out, const environment& env, const row& r);
/// Tables of medians with ratios against cknn-concurrent, the paper's targets, shape and memory.
void write_summary(const std::string& path, const environment& env, const options& opt,
                   const results& res, bool plots);

}  // namespace cknn_bench
