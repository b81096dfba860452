// SPDX-License-Identifier: BSD-3-Clause
// bench/main.cpp -- cknn-bench: the paper's comparisons (Figs. 4a and 5a), measured here.
//
//   cknn-bench [--quick] [--out DIR] [--threads 1,2,4] [--sizes 1000,10000] [--workloads
//   r3,so3,se3,planner,se3-unit,planner-unit]
//              [--structures cknn-concurrent,ompl-gnat] [--repeats N] [--budget-ms MS] [--samples
//              N]
//              [--seed N] [--planner-max N] [--churn-budget-s S] [--churn-windows N,...]
//              [--no-plots]
//
// Runs every structure on identical keys and queries, checks every structure's answers against
// brute force on a sample of queries, and writes DIR/results.csv, DIR/summary.md and (with Debian's
// /usr/bin/python3 and matplotlib) DIR/<workload>.png. `--help` lists the options. Exit status 1
// if any answer differed from brute force, 2 for a usage error.
#include <CLI/CLI.hpp>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "churn.hpp"
#include "report.hpp"
#include "suite.hpp"

namespace {

using cknn_bench::options;

/// What the command line asks for beyond `options`: values that override the mode's defaults
/// (0 or empty: keep the default) and whether to draw plots.
struct request {
  std::vector<std::size_t> extra_threads, sizes, churn_windows;
  std::size_t repeats = 0, samples = 0, planner_max = 0;
  double budget_ms = 0;
  bool plots = true;
};

/// A whole number >= 1 (CLI11's PositiveNumber would accept 1.5 and names a double's range).
const CLI::Validator whole_positive{
    [](std::string& s) {
      const bool digits = !s.empty() && s.find_first_not_of("0123456789") == std::string::npos;
      return digits && s.find_first_not_of('0') != std::string::npos
                 ? std::string()
                 : "needs a whole number >= 1, not " + s;
    },
    "N>=1"};
/// A finite number > 0.
const CLI::Validator real_positive{[](std::string& s) {
                                     char* end = nullptr;
                                     const double v = std::strtod(s.c_str(), &end);
                                     return !s.empty() && *end == '\0' && std::isfinite(v) && v > 0
                                                ? std::string()
                                                : "needs a number > 0, not " + s;
                                   },
                                   ">0"};

/// Parses argv into opt and req; prints help and exits 0 for --help, prints the error and exits
/// 2 for a usage error.
void parse(int argc, char** argv, options& opt, request& req) {
  CLI::App app{
      "cknn-bench: cknn and its peers on R^3, SO(3), SE(3) and a planner-like loop, every "
      "answer checked against brute force (exit status 1 on a mismatch, 2 on a usage error)",
      "cknn-bench"};
  app.add_flag("--quick", opt.quick,
               "sizes 10^3, 10^4; 2 repeats; 1,000 query keys; batches of 256; 16 checked queries; "
               "10 ms budget");
  app.add_option("--out", opt.out_dir, "where results.csv, summary.md and the PNGs go")
      ->type_name("DIR")
      ->capture_default_str();
  app.add_option("--threads", req.extra_threads,
                 "thread counts, added to 1 and 2 (which always run)")
      ->delimiter(',')
      ->type_name("N,...")
      ->check(whole_positive);
  app.add_option("--sizes", req.sizes,
                 "numbers of stored values (default 10^3..10^6; quick: 10^3, 10^4)")
      ->delimiter(',')
      ->type_name("N,...")
      ->check(CLI::Range(std::size_t{1}, std::size_t{0xffffffffu}));
  app.add_option("--workloads", opt.workloads,
                 "which workloads (default all six; churn only when named)")
      ->delimiter(',')
      ->type_name("NAME,...")
      ->check(CLI::IsMember({"r3", "so3", "se3", "planner", "se3-unit", "planner-unit", "churn"}));
  app.add_option("--structures", opt.structures,
                 "only these structures (names as in docs/performance.md; default all)")
      ->delimiter(',')
      ->type_name("NAME,...");
  app.add_option("--repeats", req.repeats, "fresh structures per size (default 3; quick: 2)")
      ->type_name("N")
      ->check(whole_positive);
  app.add_option("--budget-ms", req.budget_ms,
                 "per thread, query type and repeat: stop timing after this long "
                 "(default 100; quick: 10)")
      ->type_name("MS")
      ->check(real_positive);
  app.add_option(
         "--churn-budget-s", opt.churn_budget_s,
         "churn workload: seconds one structure may take at one pattern, size and thread mode; "
         "it stops at the checkpoint it is in once they are spent")
      ->type_name("S")
      ->capture_default_str()
      ->check(real_positive);
  app.add_option(
         "--churn-batch", opt.churn_batch,
         "churn workload: values each churning thread erases in one call, a range erase above 1 "
         "(then inserts as many, one by one; at most 64)")
      ->type_name("B")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1},
                         std::size_t{64}));  // below a thread's 500 live values at n = 10^3
  app.add_option("--churn-windows", req.churn_windows,
                 "churn workload: after how many windows of churn the churned structure is "
                 "compared with a fresh one "
                 "(default 1,5,10,20,40; quick: 1,2; past 10, only while n * (windows + 1) <= 2.2 "
                 "* 10^7 keys)")
      ->delimiter(',')
      ->type_name("N,...")
      ->check(whole_positive);
  app.add_option("--samples", req.samples,
                 "queries per run compared with brute force (default 32; quick: 16)")
      ->type_name("N")
      ->check(whole_positive);
  app.add_option("--seed", opt.seed, "seed of the key generator")
      ->type_name("N")
      ->capture_default_str();
  app.add_option("--planner-max", req.planner_max,
                 "largest size of the planner-like loop (default 10^5; quick: 10^4)")
      ->type_name("N")
      ->check(whole_positive);
  bool no_plots = false;
  app.add_flag("--no-plots", no_plots, "skip the PNGs");
  app.footer(
      "Operations (the CSV's op column): insert, build (static build; cknn-bulk is one "
      "insert(range, "
      "threads) into an empty tree), nearest, knn (k = 16), radius, step (planner loop), "
      "batch-nearest, "
      "batch-knn, batch-radius (one batch of query keys: cknn-bulk through cknn::batch_nearest / "
      "batch_within, flann-static through FLANN's batch search, nanoflann-static in a loop split "
      "across "
      "threads), nearest-eps0.1 ... knn-eps1 (cknn-concurrent, 1 thread, approximate with eps = "
      "0.1, "
      "0.5, 1: speed-up over eps = 0 and recall).");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int status = app.exit(e);  // prints the help (status 0) or the error and a hint
    std::exit(status == 0 ? 0 : 2);
  }
  req.plots = !no_plots;
}

}  // namespace

int main(int argc, char** argv) {
  options opt;
  request req;
  parse(argc, argv, opt, req);
  std::string command = "cknn-bench";
  for (int i = 1; i < argc; ++i) command += std::string(" ") + argv[i];
  if (opt.quick) {
    opt.sizes = {1000, 10000};
    opt.repeats = 2, opt.query_pool = 1000, opt.batch_queries = 256, opt.samples = 16,
    opt.budget_ms = 10;
    opt.linear_planner_max = 1000, opt.planner_max = 10000;
  } else {
    opt.sizes = {1000, 10000, 100000, 1000000};
  }
  if (!req.sizes.empty()) opt.sizes = req.sizes;
  if (req.repeats) opt.repeats = req.repeats;
  if (req.samples) opt.samples = req.samples;
  if (req.budget_ms > 0) opt.budget_ms = req.budget_ms;
  if (req.planner_max) opt.planner_max = req.planner_max;
  if (opt.quick) opt.churn_windows = {1, 2};
  if (!req.churn_windows.empty()) {
    std::set<std::size_t> windows(req.churn_windows.begin(),
                                  req.churn_windows.end());  // in order, once each
    opt.churn_windows.assign(windows.begin(), windows.end());
  }
  std::set<std::size_t> threads{1, 2};
  threads.insert(req.extra_threads.begin(), req.extra_threads.end());
  opt.threads.assign(threads.begin(), threads.end());

  std::filesystem::create_directories(opt.out_dir);
  const auto env = cknn_bench::describe(opt, command);
  cknn_bench::results res;
  const auto t0 = std::chrono::steady_clock::now();
  if (opt.wants_workload("r3")) cknn_bench::run_r3(opt, res);
  if (opt.wants_workload("so3")) cknn_bench::run_so3(opt, res);
  if (opt.wants_workload("se3") || opt.wants_workload("planner") ||
      opt.wants_workload("se3-unit") || opt.wants_workload("planner-unit"))
    cknn_bench::run_se3(opt, res);
  if (opt.wants_workload("churn"))
    cknn_bench::run_churn(opt, res, env);  // only when named (bench/churn.hpp)
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const std::string csv = opt.out_dir + "/results.csv";
  cknn_bench::write_csv(csv, env, res);
  bool drawn = false;
  if (req.plots) {
    const std::string cmd = std::string("/usr/bin/python3 '") + CKNN_BENCH_PLOT_SCRIPT + "' '" +
                            csv + "' '" + opt.out_dir + "'";
    drawn = std::system(cmd.c_str()) == 0;
    if (!drawn)
      std::fprintf(stderr, "cknn-bench: plotting failed (%s); the CSV is complete\n", cmd.c_str());
  }
  cknn_bench::write_summary(opt.out_dir + "/summary.md", env, opt, res, drawn);

  std::size_t checked = 0;
  for (const auto& r : res.rows) checked += r.checked;
  std::fprintf(
      stderr,
      "cknn-bench: %zu rows, %zu answers checked against brute force, %zu mismatches, %.1f s; "
      "wrote %s\n",
      res.rows.size(), checked, res.errors.size(), res.seconds, opt.out_dir.c_str());
  for (const auto& e : res.errors) std::fprintf(stderr, "MISMATCH %s\n", e.c_str());
  return res.errors.empty() ? 0 : 1;
}
