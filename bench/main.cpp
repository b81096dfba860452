// bench/main.cpp -- cknn-bench: the paper's comparisons (Figs. 4a and 5a), measured here.
//
//   cknn-bench [--quick] [--out DIR] [--threads 1,2,4] [--sizes 1000,10000] [--workloads r3,so3,se3,planner]
//              [--structures cknn-concurrent,ompl-gnat] [--repeats N] [--budget-ms MS] [--samples N]
//              [--seed N] [--planner-max N] [--no-plots]
//
// Runs every structure on identical keys and queries, checks every structure's answers against
// brute force on a sample of queries, and writes DIR/results.csv, DIR/summary.md and (with Debian's
// /usr/bin/python3 and matplotlib) DIR/<workload>.png. Exit status 1 if any answer differed from
// brute force, 2 for a usage error.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "churn.hpp"
#include "report.hpp"
#include "suite.hpp"

namespace {

using cknn_bench::options;

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}
std::vector<std::size_t> split_sizes(const std::string& s) {
  std::vector<std::size_t> out;
  for (const auto& x : split(s)) out.push_back(std::stoul(x));
  return out;
}

[[noreturn]] void usage(const std::string& why) {
  std::fprintf(stderr,
               "cknn-bench: %s\nusage: cknn-bench [--quick] [--out DIR] [--threads 1,2,4] [--sizes N,...] "
               "[--workloads r3,so3,se3,planner] [--structures NAME,...] [--repeats N] [--budget-ms MS] "
               "[--samples N] [--seed N] [--planner-max N] [--no-plots]\n",
               why.c_str());
  std::exit(2);
}

}  // namespace

int main(int argc, char** argv) {
  options opt;
  std::string command = "cknn-bench";
  std::vector<std::size_t> extra_threads, sizes;
  std::size_t repeats = 0, samples = 0, planner_max = 0;
  double budget = 0;
  bool plots = true;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      command += " " + a;
      auto value = [&]() -> std::string {
        if (i + 1 >= argc) usage(a + " needs a value");
        command += std::string(" ") + argv[i + 1];
        return argv[++i];
      };
      if (a == "--quick") opt.quick = true;
      else if (a == "--out") opt.out_dir = value();
      else if (a == "--threads") extra_threads = split_sizes(value());
      else if (a == "--sizes") sizes = split_sizes(value());
      else if (a == "--workloads") opt.workloads = split(value());
      else if (a == "--structures") opt.structures = split(value());
      else if (a == "--repeats") repeats = std::stoul(value());
      else if (a == "--budget-ms") budget = std::stod(value());
      else if (a == "--samples") samples = std::stoul(value());
      else if (a == "--seed") opt.seed = std::stoull(value());
      else if (a == "--planner-max") planner_max = std::stoul(value());
      else if (a == "--no-plots") plots = false;
      else usage("unknown argument " + a);
    }
  } catch (const std::logic_error&) {
    usage("a numeric argument is not a number");
  }
  for (const auto& w : opt.workloads)
    if (w != "r3" && w != "so3" && w != "se3" && w != "planner" && w != "churn") usage("unknown workload " + w);
  if (opt.quick) {
    opt.sizes = {1000, 10000};
    opt.repeats = 2, opt.query_pool = 1000, opt.samples = 16, opt.budget_ms = 10;
    opt.linear_planner_max = 1000, opt.planner_max = 10000;
  } else {
    opt.sizes = {1000, 10000, 100000, 1000000};
  }
  if (!sizes.empty()) opt.sizes = sizes;
  if (repeats) opt.repeats = repeats;
  if (samples) opt.samples = samples;
  if (budget > 0) opt.budget_ms = budget;
  if (planner_max) opt.planner_max = planner_max;
  std::set<std::size_t> threads{1, 2};
  for (std::size_t t : extra_threads)
    if (t > 0) threads.insert(t);
  opt.threads.assign(threads.begin(), threads.end());
  for (std::size_t n : opt.sizes)
    if (n == 0 || n > 0xffffffffu) usage("sizes must be in [1, 2^32)");

  std::filesystem::create_directories(opt.out_dir);
  const auto env = cknn_bench::describe(opt, command);
  cknn_bench::results res;
  const auto t0 = std::chrono::steady_clock::now();
  if (opt.wants_workload("r3")) cknn_bench::run_r3(opt, res);
  if (opt.wants_workload("so3")) cknn_bench::run_so3(opt, res);
  if (opt.wants_workload("se3") || opt.wants_workload("planner")) cknn_bench::run_se3(opt, res);
  if (opt.wants_workload("churn")) cknn_bench::run_churn(opt, res);  // only when named (bench/churn.hpp)
  res.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  const std::string csv = opt.out_dir + "/results.csv";
  cknn_bench::write_csv(csv, env, res);
  bool drawn = false;
  if (plots) {
    const std::string cmd = std::string("/usr/bin/python3 '") + CKNN_BENCH_PLOT_SCRIPT + "' '" + csv + "' '" +
                            opt.out_dir + "'";
    drawn = std::system(cmd.c_str()) == 0;
    if (!drawn) std::fprintf(stderr, "cknn-bench: plotting failed (%s); the CSV is complete\n", cmd.c_str());
  }
  cknn_bench::write_summary(opt.out_dir + "/summary.md", env, opt, res, drawn);

  std::size_t checked = 0;
  for (const auto& r : res.rows) checked += r.checked;
  std::fprintf(stderr, "cknn-bench: %zu rows, %zu answers checked against brute force, %zu mismatches, %.1f s; "
               "wrote %s\n", res.rows.size(), checked, res.errors.size(), res.seconds, opt.out_dir.c_str());
  for (const auto& e : res.errors) std::fprintf(stderr, "MISMATCH %s\n", e.c_str());
  return res.errors.empty() ? 0 : 1;
}
