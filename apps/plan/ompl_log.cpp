// SPDX-License-Identifier: BSD-3-Clause
// Writing cknn-plan's runs as an OMPL benchmark log, and the machine facts the log names (see
// ompl_log.hpp).
#include "ompl_log.hpp"

#include <unistd.h>

#include <charconv>
#include <cmath>
#include <fstream>
#include <map>
#include <thread>

namespace cknn::planner::apps {

namespace {

/// OMPL's ompl::base::PlannerStatus values in their enum order; a run's "status ENUM" indexes it.
constexpr const char* status_names[] = {
    "Unknown status",         "Invalid start", "Invalid goal",
    "Unrecognized goal type", "Timeout",       "Approximate solution",
    "Exact solution",         "Crash",         "Abort"};
constexpr int status_timeout = 4, status_exact = 6;

/// The progress properties, sorted as OMPL sorts them; a row's values follow this order.
constexpr const char* progress_names[] = {"best cost REAL", "graph states INTEGER",
                                          "iterations INTEGER", "time REAL"};

std::map<std::string, std::string> run_properties(const ompl_run& run) {
  const prrt_result& r = run.result;
  std::map<std::string, std::string> p;
  p["time REAL"] = log_number(r.elapsed);
  p["memory REAL"] = log_number(run.memory_mb);
  p["status ENUM"] = std::to_string(r.solved ? status_exact : status_timeout);
  p["solved BOOLEAN"] = std::to_string(int{r.solved});
  p["best cost REAL"] = log_number(r.best_cost);
  p["iterations INTEGER"] = std::to_string(r.samples);
  p["graph states INTEGER"] = std::to_string(r.nodes);
  p["graph motions INTEGER"] = std::to_string(r.nodes ? r.nodes - 1 : 0);  // a tree's edges
  p["seed INTEGER"] = std::to_string(run.seed);
  if (r.solved) {
    p["approximate solution BOOLEAN"] = std::to_string(0);  // PRRT* reaches the goal exactly
    p["solution length REAL"] = log_number(r.best_cost);
    p["solution segments INTEGER"] = std::to_string(r.path.size() - 1);
    p["first solution time REAL"] = log_number(r.first_solution_time);
    p["first solution iterations INTEGER"] = std::to_string(r.first_solution_samples);
  }
  if (run.simplified_cost) {
    p["simplification time REAL"] = log_number(run.simplify_seconds);
    p["simplified solution length REAL"] = log_number(*run.simplified_cost);
    p["simplified solution segments INTEGER"] = std::to_string(run.simplified_states - 1);
  }
  return p;
}

}  // namespace

std::string log_number(double v) {
  char text[32];
  const auto end = std::to_chars(text, text + sizeof text, v).ptr;
  return {text, end};
}

void write_ompl_log(std::ostream& out, const ompl_experiment& e) {
  out << "cknn version " << e.version << '\n'
      << "Experiment " << (e.name.empty() ? "NO_NAME" : e.name) << '\n'
      << "0 experiment properties\n"
      << "Running on " << (e.host.empty() ? "UNKNOWN" : e.host) << '\n'
      << "Starting at " << e.start_time << '\n'
      << "<<<|\n"
      << e.setup << "|>>>\n"
      << "<<<|\n"
      << e.cpu << "|>>>\n"
      << e.seed << " is the random seed\n"
      << log_number(e.time_limit) << " seconds per run\n"
      << "0 MB per run\n"  // no memory limit
      << e.runs.size() << " runs per planner\n"
      << log_number(e.total_seconds) << " seconds spent to collect the data\n"
      << "1 enum type\nstatus";
  for (const char* s : status_names) out << '|' << s;
  out << "\n1 planners\n" << ompl_planner_name << '\n';

  out << e.settings.size() << " common properties\n";
  for (const auto& [name, value] : e.settings) out << name << " = " << value << '\n';

  std::vector<std::map<std::string, std::string>> runs;
  std::map<std::string, bool> names;  // the union over runs, sorted
  for (const ompl_run& run : e.runs) {
    runs.push_back(run_properties(run));
    for (const auto& entry : runs.back()) names[entry.first] = true;
  }
  out << names.size() << " properties for each run\n";
  for (const auto& entry : names) out << entry.first << '\n';
  out << runs.size() << " runs\n";
  for (const auto& run : runs) {
    for (const auto& entry : names) {
      const auto it = run.find(entry.first);
      if (it != run.end()) out << it->second;  // absent: an empty value
      out << "; ";
    }
    out << '\n';
  }

  out << std::size(progress_names) << " progress properties for each run\n";
  for (const char* name : progress_names) out << name << '\n';
  out << e.runs.size() << " runs\n";
  for (const ompl_run& run : e.runs) {
    for (const convergence_row& row : run.result.convergence)
      out << log_number(row.best_cost) << ',' << row.tree_size << ',' << row.samples << ','
          << log_number(row.time) << ",;";
    out << '\n';
  }
  out << ".\n";
}

std::string host_name() {
  char name[256] = {};
  if (gethostname(name, sizeof name - 1) != 0 || name[0] == '\0') return "UNKNOWN";
  return name;
}

std::string cpu_description() {
  std::string text;
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line) && !line.empty();) text += line + '\n';
  return text + "hardware threads: " + std::to_string(std::thread::hardware_concurrency()) + '\n';
}

double resident_mb() {
  std::ifstream in("/proc/self/statm");
  double size = 0, resident = 0;
  if (!(in >> size >> resident)) return 0;
  return resident * double(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

}  // namespace cknn::planner::apps
