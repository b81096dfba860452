#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn-plan's runs as an OMPL benchmark log: the text format that OMPL's
// ompl::tools::Benchmark::saveResultsToStream writes and ompl_benchmark_statistics.py turns into
// the SQLite database that Planner Arena shows. One experiment, one planner
// ("geometric_PRRTstar"), one entry per run with OMPL's run properties where PRRT* has them
// (docs/plan-your-scene.md lists them) and the convergence rows as progress properties.
// Thread contract: plain functions and values; called from main only.
#include <cknn/planner/prrt_star.hpp>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <utility>
#include <vector>

namespace cknn::planner::apps {

/// One solve as the log records it.
struct ompl_run {
  std::uint64_t seed = 0;
  double memory_mb = 0;  ///< growth of the process's resident set over the solve
  prrt_result result;
  /// Set for a solved run with --simplify: the simplified path's cost and state count, and the
  /// seconds simplification took.
  std::optional<double> simplified_cost;
  std::size_t simplified_states = 0;
  double simplify_seconds = 0;
};

struct ompl_experiment {
  std::string name;        ///< "Experiment <name>": the scene's name
  std::string version;     ///< cknn's version, written as "cknn version <version>"
  std::string host, cpu;   ///< hostname and CPU description (cpu may span lines)
  std::string start_time;  ///< local time the first run began, YYYY-MM-DDTHH:MM:SS
  std::string setup;       ///< the problem and the command line, lines of text
  std::uint64_t seed = 0;  ///< the first run's seed
  double time_limit = 0;   ///< seconds per run
  double total_seconds = 0;
  /// The planner's settings, written as OMPL's "common properties" (name = value), sorted.
  std::vector<std::pair<std::string, std::string>> settings;
  std::vector<ompl_run> runs;
};

/// OMPL's planner name for PRRT* in the log.
inline constexpr const char* ompl_planner_name = "geometric_PRRTstar";

/// Writes e in OMPL's benchmark log format.
void write_ompl_log(std::ostream& out, const ompl_experiment& e);

/// A number as the log writes it: the shortest text that reads back to v; "inf" and "nan".
std::string log_number(double v);

/// This machine's hostname ("UNKNOWN" when unavailable).
std::string host_name();
/// The first processor's entry of /proc/cpuinfo and the count of hardware threads.
std::string cpu_description();
/// The process's resident set size in MB (0 when /proc/self/statm is unreadable).
double resident_mb();

}  // namespace cknn::planner::apps
