// SPDX-License-Identifier: BSD-3-Clause
// bench/report.cpp -- results.csv and summary.md.
#include "report.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <limits>
#include <map>
#include <optional>
#include <set>
#include <sstream>
#include <thread>

namespace cknn_bench {
namespace {

std::string cpu_model() {
  std::ifstream in("/proc/cpuinfo");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("model name", 0) == 0) {
      const auto colon = line.find(':');
      return colon == std::string::npos ? line : line.substr(colon + 2);
    }
  return "unknown";
}

std::string fmt(double x, int precision = 3) {
  if (std::isnan(x)) return "";
  std::ostringstream s;
  s.precision(precision);
  s << x;
  return s.str();
}
/// An optional field: empty when the row did not measure it.
std::string fmt(const std::optional<double>& x, int precision = 3) {
  return x ? fmt(*x, precision) : "";
}

/// A time in ns, shown in the unit that keeps it short.
std::string fmt_time(double ns) {
  char buf[32];
  if (ns >= 1e6)
    std::snprintf(buf, sizeof buf, "%.2f ms", ns / 1e6);
  else if (ns >= 1e3)
    std::snprintf(buf, sizeof buf, "%.2f us", ns / 1e3);
  else
    std::snprintf(buf, sizeof buf, "%.0f ns", ns);
  return buf;
}

constexpr double nan = std::numeric_limits<double>::quiet_NaN();

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

using key =
    std::tuple<std::string, std::string, std::string, std::size_t, std::size_t>;  // s, w, op, n, t
std::map<key, const row*> index_rows(const results& res) {
  std::map<key, const row*> m;
  for (const row& r : res.rows) m[{r.structure, r.workload, r.op, r.size, r.threads}] = &r;
  return m;
}

/// Approximate k-nearest rows (op "nearest-eps<e>", "knn-eps<e>") carry their eps.
bool approximate(const row& r) { return r.approx.has_value(); }

/// The structure a row's time is compared with: build and batch rows with cknn-bulk (the bulk
/// build and its batches), every other row with cknn-concurrent.
const char* base_structure(const std::string& op) {
  return op == "build" || op.rfind("batch-", 0) == 0 ? "cknn-bulk" : "cknn-concurrent";
}

const char* op_title(const std::string& op) {
  if (op == "insert") return "insert";
  if (op == "build") return "static build (per value)";
  if (op == "batch-nearest") return "batch 1-nearest (wall time per query)";
  if (op == "batch-knn") return "batch k-nearest, k = 16 (wall time per query)";
  if (op == "batch-radius") return "batch radius, ~16 results (wall time per query)";
  if (op == "nearest") return "1-nearest";
  if (op == "knn") return "k-nearest, k = 16";
  if (op == "radius") return "radius (~16 results)";
  if (op == "step") return "planner-like step (insert + 1-nearest + k-nearest)";
  return op.c_str();
}

/// Ratios of a churn row set (bench/churn.hpp) against the fresh structure of the same values:
/// bytes, 1-nearest and 16-nearest time churned / fresh, and erase+insert time / an insert into
/// the fresh structure at n values (`churn`) and / the mean insert of its build (`churn_build`);
/// `floor`: an erase plus an insert on the fresh structure at n values, no churn before them, /
/// that insert (what erase+insert / insert-at-n would be if churn left nothing behind);
/// `floor16`: the same with the erases made 16 to a call (cknn's range erase).
struct churn_ratios {
  std::optional<double> bytes, nearest1, nearest16, churn, churn_build, floor, floor16;
};
template <class Find>
churn_ratios churn_at(const Find& find, const std::string& s, const std::string& w, std::size_t n,
                      const std::string& mode, std::size_t windows) {
  const std::size_t t = mode == "1" ? 1 : 2;
  const std::string at = mode + "/w" + std::to_string(windows) + "/";
  auto ratio = [&](const std::string& a, const std::string& b,
                   bool bytes) -> std::optional<double> {
    const row* x = find(s, w, at + a, n, t);
    const row* y = find(s, w, at + b, n, t);
    if (!x || !y) return std::nullopt;
    if (bytes && (!x->memory || !y->memory)) return std::nullopt;
    const double num = bytes ? x->memory->bytes_per_value : x->ns_median;
    const double den = bytes ? y->memory->bytes_per_value : y->ns_median;
    if (!(den > 0) || std::isnan(num)) return std::nullopt;
    return num / den;
  };
  auto plus_one = [](std::optional<double> x) {
    return x ? std::optional<double>(1 + *x) : std::nullopt;
  };
  return {ratio("nearest-1/churned", "nearest-1/fresh", true),
          ratio("nearest-1/churned", "nearest-1/fresh", false),
          ratio("nearest-16/churned", "nearest-16/fresh", false),
          ratio("erase+insert", "insert-at-n", false),
          ratio("erase+insert", "insert-fresh", false),
          plus_one(ratio("erase-at-n", "insert-at-n", false)),
          plus_one(ratio("erase16-at-n", "insert-at-n", false))};
}
const std::vector<std::size_t> churn_windows{10, 20, 40};
const std::vector<std::string> churn_modes{"1", "2q", "2c"};

}  // namespace

environment describe(const options& opt, const std::string& command) {
  environment e;
  e.command = command;
  const std::time_t now = std::time(nullptr);
  char buf[64];
  std::strftime(buf, sizeof buf, "%Y-%m-%d %H:%M:%S UTC", std::gmtime(&now));
  e.date = buf;
  e.compiler = CKNN_BENCH_COMPILER;
  e.flags = CKNN_BENCH_FLAGS;
  e.cpu = cpu_model();
  e.hardware_threads = std::thread::hardware_concurrency();
  e.seed = opt.seed;
  e.mode = opt.quick ? "quick" : "full";
  return e;
}

void write_csv_header(std::ostream& out, const environment& env) {
  out << "# command: " << env.command << "\n# date: " << env.date
      << "\n# compiler: " << env.compiler << "\n# flags: " << env.flags << "\n# cpu: " << env.cpu
      << " (" << env.hardware_threads << " hardware threads)\n# seed: " << env.seed
      << "\n# mode: " << env.mode << "\n";
  out << "structure,workload,size,threads,op,locking,ns_per_op_min,ns_per_op_median,ns_per_op_max,"
         "throughput_ops_per_s,lock_wait_share,repeats,ops,k,radius,bytes_per_value,"
         "structure_bytes_per_value,depth,mean_leaf_fill,keys_per_query,bounds_per_query,checked,"
         "errors,seed,"
         "eps,speedup,recall,floor_keys_per_query,floor_bounds_per_query\n";
}

void write_csv_row(std::ostream& out, const environment& env, const row& r) {
  const memory_shape m = r.memory.value_or(memory_shape{.bytes_per_value = nan});
  const visit_counts none{nan, nan};
  const visit_counts v = r.visits.value_or(none), floor = r.knn_floor.value_or(none);
  const approximation a =
      r.approx.value_or(approximation{.eps = nan, .speedup = std::nullopt, .recall = nan});
  out << csv_field(r.structure) << ',' << r.workload << ',' << r.size << ',' << r.threads << ','
      << r.op << ',' << csv_field(r.locking) << ',' << fmt(r.ns_min, 6) << ','
      << fmt(r.ns_median, 6) << ',' << fmt(r.ns_max, 6) << ',' << fmt(r.throughput, 6) << ','
      << fmt(r.lock_wait_share, 4) << ',' << r.repeats << ',' << r.ops << ','
      << (r.k ? std::to_string(r.k) : "") << ',' << fmt(r.radius, 6) << ','
      << fmt(m.bytes_per_value, 5) << ',' << fmt(m.structure_bytes_per_value, 5) << ','
      << fmt(m.depth, 4) << ',' << fmt(m.mean_leaf_fill, 4) << ',' << fmt(v.keys, 5) << ','
      << fmt(v.bounds, 5) << ',' << r.checked << ',' << r.errors << ',' << env.seed << ','
      << fmt(a.eps, 3) << ',' << fmt(a.speedup, 4) << ',' << fmt(a.recall, 4) << ','
      << fmt(floor.keys, 5) << ',' << fmt(floor.bounds, 5) << '\n';
}

void write_csv(const std::string& path, const environment& env, const results& res) {
  std::ofstream out(path);
  write_csv_header(out, env);
  for (const row& r : res.rows) write_csv_row(out, env, r);
}

void write_summary(const std::string& path, const environment& env, const options& opt,
                   const results& res, bool plots) {
  const auto rows = index_rows(res);
  auto find = [&](const std::string& s, const std::string& w, const std::string& op, std::size_t n,
                  std::size_t t) -> const row* {
    const auto it = rows.find({s, w, op, n, t});
    return it == rows.end() ? nullptr : it->second;
  };
  std::ofstream out(path);
  std::size_t checked = 0, errors = 0;
  for (const row& r : res.rows) checked += r.checked, errors += r.errors;
  out << "# cknn-bench results (" << env.mode << " mode)\n\n"
      << "| | |\n|---|---|\n| command | `" << env.command << "` |\n| date | " << env.date
      << " |\n| compiler | " << env.compiler << " |\n| flags | `" << env.flags << "` |\n| CPU | "
      << env.cpu << " (" << env.hardware_threads << " hardware threads) |\n| seed | " << env.seed
      << " |\n| running time | " << fmt(res.seconds, 4) << " s |\n"
      << "| correctness | " << checked << " answers compared with brute force, " << errors
      << " mismatches |\n\n";
  if (!res.errors.empty()) {
    out << "## Mismatches against brute force\n\n";
    for (const auto& e : res.errors) out << "- " << e << "\n";
    out << "\n";
  }
  out << "Times are medians of " << opt.repeats << " repeats (1 at n >= " << opt.big_size
      << ", and for the planner-like loop at n >= " << opt.planner_max
      << ") in time per operation per calling thread, lock waits included; the ratio in brackets "
         "is that "
         "time over cknn-concurrent's in the same workload, size and thread count (above 1: "
         "cknn-concurrent "
         "is faster); for static builds and batches, over cknn-bulk's (the tree built by one "
         "insert(range, threads)). Build and batch times are the wall time of one call over the "
         "values "
         "built or the queries answered; nanoflann and FLANN build on one thread at every thread "
         "count.\n\n";

  // ---- targets from the issue ----
  out << "## Targets\n\n| target | measured | met |\n|---|---|---|\n";
  auto ratio = [&](const std::string& a, const std::string& b, const std::string& w,
                   const std::string& op, std::size_t n, std::size_t t) -> std::optional<double> {
    const row* x = find(a, w, op, n, t);
    const row* y = find(b, w, op, n, t);
    if (!x || !y || x->ns_median <= 0) return std::nullopt;
    return y->ns_median / x->ns_median;
  };
  auto target = [&](const std::string& what, std::optional<double> v, double need,
                    bool at_most = false, const std::string& unit = "x") {
    out << "| " << what << " | " << (v ? fmt(*v) + unit : std::string("not run")) << " | "
        << (v ? ((at_most ? *v <= need : *v >= need) ? "yes" : "**no**") : "-") << " |\n";
  };
  const std::size_t big = *std::max_element(opt.sizes.begin(), opt.sizes.end());
  const std::string at = " (n = " + std::to_string(big) + ")";
  // Against nigh, the paper authors' implementation (rows present when it was built).
  std::set<std::size_t> planner_sizes;
  for (const row& r : res.rows)
    if (r.workload == "planner") planner_sizes.insert(r.size);
  for (std::size_t pn : planner_sizes) {
    const std::string pat = " (n = " + std::to_string(pn) + ")";
    for (std::size_t t : opt.threads)
      target("planner loop, " + std::to_string(t) +
                 " thread(s): nigh-concurrent step time / cknn-concurrent's >= 1.5" + pat,
             ratio("cknn-concurrent", "nigh-concurrent", "planner", "step", pn, t), 1.5);
    const auto locked = ratio("cknn-concurrent", "nigh-locked", "planner", "step", pn, 1);
    const auto single = ratio("cknn-concurrent", "nigh-nothreadsafety", "planner", "step", pn, 1);
    std::optional<double> best;
    if (locked && single) best = std::min(*locked, *single);
    target(
        "planner loop, 1 thread: best of nigh-locked / nigh-nothreadsafety over cknn-concurrent >= "
        "1.2" +
            pat,
        best, 1.2);
  }
  for (const char* w : {"se3", "so3", "r3"})
    for (const char* op : {"nearest", "knn", "radius"})
      target(std::string(w) + ", 1 thread: nigh-concurrent " + op +
                 " time / cknn-concurrent's >= 2" + at,
             ratio("cknn-concurrent", "nigh-concurrent", w, op, big, 1), 2);
  target("R^3, 1 thread: nanoflann-static 1-nearest time / cknn-concurrent's >= 1" + at,
         ratio("cknn-concurrent", "nanoflann-static", "r3", "nearest", big, 1), 1);
  target("R^3 static build, 1 thread: nanoflann-static build time / cknn-bulk's >= 1" + at,
         ratio("cknn-bulk", "nanoflann-static", "r3", "build", big, 1), 1);
  target("R^3 static build, 2 threads: nanoflann-static build time / cknn-bulk's > 1" + at,
         ratio("cknn-bulk", "nanoflann-static", "r3", "build", big, 2), std::nextafter(1.0, 2.0));
  for (const char* w : {"se3", "so3", "r3"}) {
    const auto st = ratio("cknn-concurrent", "cknn-single_thread", w, "insert", big, 1);
    target(std::string(w) + ", 1 thread: cknn-concurrent insert time / single_thread's <= 1.2" + at,
           st ? std::optional<double>(1 / *st) : std::nullopt, 1.2, true);
    target(
        std::string(w) + ", 1 thread: nigh-concurrent insert time / cknn-concurrent's >= 1.3" + at,
        ratio("cknn-concurrent", "nigh-concurrent", w, "insert", big, 1), 1.3);
  }
  {
    const row* k = find("cknn-concurrent", "se3", "knn", big, 1);
    // The floor says what the regions allow: no exact search over the same tree visits fewer keys.
    std::string floors;
    for (const char* s : {"cknn-concurrent", "cknn-concurrent-leaf8"})
      if (const row* f = find(s, "se3", "knn", big, 1); f && f->visits && f->knn_floor)
        floors += std::string(floors.empty() ? "; " : ", ") + s + " " +
                  fmt(std::round(f->visits->keys), 7) + " keys, floor " +
                  fmt(std::round(f->knn_floor->keys), 7);
    target("SE(3) 16-nearest: keys visited per query <= 400" + at + floors,
           k && k->visits ? std::optional<double>(k->visits->keys) : std::nullopt, 400, true,
           " keys");
  }
  std::size_t un = 0;
  for (const row& r : res.rows)
    if (r.workload == "planner-unit") un = std::max(un, r.size);
  target(
      "planner loop in OMPL's SE(3) scaling, 1 thread: ompl-gnat step time / cknn-concurrent's >= "
      "1.5 (n = " +
          std::to_string(un) + ")",
      ratio("cknn-concurrent", "ompl-gnat", "planner-unit", "step", un, 1), 1.5);
  target("SE(3), 1 thread: ompl-gnat 16-nearest time / cknn-concurrent's >= 2" + at,
         ratio("cknn-concurrent", "ompl-gnat", "se3", "knn", big, 1), 2);
  {
    std::size_t pn = planner_sizes.empty() ? 0 : *planner_sizes.rbegin();
    const std::string pat = " (n = " + std::to_string(pn) + ")";
    const row* one = find("cknn-concurrent", "planner", "step", pn, 1);
    const row* two = find("cknn-concurrent", "planner", "step", pn, 2);
    const row* lock2 = find("cknn-locked", "planner", "step", pn, 2);
    target("planner loop: cknn-concurrent throughput, 2 threads / 1 thread >= 1.9" + pat,
           one && two ? std::optional<double>(two->throughput / one->throughput) : std::nullopt,
           1.9);
    target("planner loop, 2 threads: cknn-concurrent throughput / cknn-locked's >= 1.8" + pat,
           two && lock2 ? std::optional<double>(two->throughput / lock2->throughput) : std::nullopt,
           1.8);
  }
  for (const char* w : {"r3", "se3"}) {
    const row* c = find("cknn-concurrent", w, "insert", big, 1);
    const row* s = find("cknn-single_thread", w, "insert", big, 1);
    target(std::string("memory, ") + w +
               ": cknn-concurrent bytes per value / single_thread's <= 1.15" + at,
           c && s && c->memory && s->memory
               ? std::optional<double>(c->memory->structure_bytes_per_value /
                                       s->memory->structure_bytes_per_value)
               : std::nullopt,
           1.15, true);
  }
  std::map<std::string, std::set<std::size_t>> churn_sizes;  // workload -> sizes with churn rows
  for (const row& r : res.rows)
    if (r.workload.rfind("churn-", 0) == 0) churn_sizes[r.workload].insert(r.size);
  for (const auto& [w, sizes] : churn_sizes)
    for (std::size_t n : sizes) {
      if (n < 10000) continue;
      const churn_ratios c = churn_at(find, "cknn-concurrent", w, n, "1", 20);
      const std::string pat = ", 1 thread, after 20 windows (n = " + std::to_string(n) + ")";
      target(w + ": bytes per value churned / fresh <= 1.25" + pat, c.bytes, 1.25, true);
      target(w + ": 1-nearest time churned / fresh <= 1.25" + pat, c.nearest1, 1.25, true);
      target(w + ": 16-nearest time churned / fresh <= 1.25" + pat, c.nearest16, 1.25, true);
      target(w + ": erase+insert time / insert into fresh at n values <= 2" + pat, c.churn, 2,
             true);
      if (c.floor)  // context for the row above, not a target
        out << "| " << w
            << ": (erase + insert on the fresh structure at n values) / that insert, the floor of "
               "the "
            << "row above" << pat << " | " << fmt(*c.floor) << "x | - |\n";
      if (c.floor16)
        out << "| " << w << ": the same, erased 16 to a call (range erase)" << pat << " | "
            << fmt(*c.floor16) << "x | - |\n";
    }
  out << "\n";

  // ---- time tables ----
  std::vector<std::string> workloads;
  for (const row& r : res.rows)
    if (std::find(workloads.begin(), workloads.end(), r.workload) == workloads.end())
      workloads.push_back(r.workload);
  for (const auto& w : workloads) {
    out << "## " << w << "\n\n";
    if (plots) out << "![" << w << "](" << w << ".png)\n\n";
    if (w.rfind("churn-", 0) == 0) {  // ratios against a fresh structure, not times
      out << "Each cell: bytes per live value churned / fresh, 1-nearest and 16-nearest time "
             "churned / "
             "fresh, and erase+insert time / insert time into the fresh structure once it holds n "
             "values "
             "(in brackets: / the mean insert time of its build from 0 to n), after that many "
             "windows "
             "(threads 1: one thread churns; 2q: one churns, one queries; 2c: two churn). -: not "
             "measured "
             "(fewer windows at this size, or the run's time budget ran out first).\n\n"
          << "| structure | n | threads |";
      for (std::size_t cp : churn_windows) out << " " << cp << " windows |";
      out << "\n|---|---|---|";
      for (std::size_t i = 0; i < churn_windows.size(); ++i) out << "---|";
      out << "\n";
      std::vector<std::string> structures;
      for (const row& r : res.rows)
        if (r.workload == w &&
            std::find(structures.begin(), structures.end(), r.structure) == structures.end())
          structures.push_back(r.structure);
      for (const auto& st : structures)
        for (std::size_t n : churn_sizes[w])
          for (const auto& mode : churn_modes) {
            std::ostringstream line;
            line << "| " << st << " | " << n << " | " << mode << " |";
            bool any = false;
            for (std::size_t cp : churn_windows) {
              const churn_ratios c = churn_at(find, st, w, n, mode, cp);
              auto f = [](const std::optional<double>& v) {
                return v ? fmt(*v, 3) : std::string("-");
              };
              any = any || c.bytes || c.nearest1 || c.nearest16 || c.churn;
              line << " " << f(c.bytes) << " / " << f(c.nearest1) << " / " << f(c.nearest16)
                   << " / " << f(c.churn) << " (" << f(c.churn_build) << ") |";
            }
            if (any) out << line.str() << "\n";
          }
      out << "\n";
      continue;
    }
    std::vector<std::string> structures, ops;
    std::set<std::size_t> sizes;
    for (const row& r : res.rows) {
      if (r.workload != w) continue;
      if (std::find(structures.begin(), structures.end(), r.structure) == structures.end())
        structures.push_back(r.structure);
      if (!approximate(r) && std::find(ops.begin(), ops.end(), r.op) == ops.end())
        ops.push_back(r.op);
      sizes.insert(r.size);
    }
    for (const auto& op : ops) {
      out << "### " << op_title(op) << "\n\n| structure | threads |";
      for (std::size_t n : sizes) out << " n = " << n << " |";
      out << "\n|---|---|";
      for (std::size_t i = 0; i < sizes.size(); ++i) out << "---|";
      out << "\n";
      for (const auto& s : structures)
        for (std::size_t t : opt.threads) {
          bool any = false;
          std::string line = "| " + s + " | " + std::to_string(t) + " |";
          for (std::size_t n : sizes) {
            const row* r = find(s, w, op, n, t);
            const row* base = find(base_structure(op), w, op, n, t);
            std::string cell;
            if (r) {
              any = true;
              cell = fmt_time(r->ns_median);
              if (base && base->ns_median > 0)
                cell += " (" + fmt(r->ns_median / base->ns_median, 3) + "x)";
              if (r->lock_wait_share && r->threads > 1)
                cell += ", " + fmt(100 * *r->lock_wait_share, 2) + "% waiting";
            }
            line += " " + cell + " |";
          }
          if (any) out << line << "\n";
        }
      out << "\n";
    }
    // shape and memory at each size, one thread
    out << "### memory and shape (1 thread)\n\n| structure | n | heap bytes per value | structure "
           "bytes per value "
           "| depth | mean leaf fill |\n|---|---|---|---|---|---|\n";
    for (const auto& s : structures)
      for (std::size_t n : sizes) {
        const row* r = find(s, w, w.rfind("planner", 0) == 0 ? "step" : "insert", n, 1);
        if (!r) r = find(s, w, "build", n, 1);
        if (!r || !r->memory) continue;
        const memory_shape& m = *r->memory;
        out << "| " << s << " | " << n << " | " << fmt(m.bytes_per_value, 4) << " | "
            << fmt(m.structure_bytes_per_value, 4) << " | " << fmt(m.depth, 3) << " | "
            << fmt(m.mean_leaf_fill, 3) << " |\n";
      }
    out << "\n";
    // approximate k-nearest: time, speed-up over eps = 0 in the same run, recall
    bool header = false;
    for (const row& r : res.rows) {
      if (r.workload != w || !approximate(r)) continue;
      if (!header)
        out << "### approximate k-nearest (" << r.structure << ", " << r.threads << " thread)\n\n"
            << "| k | eps | n | time per query | speed-up over eps = 0 | recall "
               "|\n|---|---|---|---|---|---|\n";
      header = true;
      out << "| " << r.k << " | " << fmt(r.approx->eps) << " | " << r.size << " | "
          << fmt_time(r.ns_median) << " | " << fmt(r.approx->speedup) << "x | "
          << fmt(r.approx->recall) << " |\n";
    }
    if (header) out << "\n";
  }
  out << "Heap bytes per value: growth of the allocator's bytes in use while the structure was "
         "built, "
         "over n (it includes a structure's own copy of the keys; OMPL and nanoflann store ids "
         "only and "
         "read the keys from the workload, which is not counted). Structure bytes: what the "
         "structure "
         "reports of itself (cknn: tree_stats::bytes, retired leaves included; lockfree-kd: its "
         "nodes).\n\n"
         "Approximate k-nearest: the i-th result within (1 + eps) of the true i-th distance, "
         "checked on every "
         "checked query; speed-up is the time per query at eps = 0 over that at eps, timed in the "
         "same "
         "repeat; recall is the share of the true k nearest returned (a result within the true "
         "k-th "
         "distance counts as found), averaged over the checked queries.\n";
}

}  // namespace cknn_bench
