// SPDX-License-Identifier: BSD-3-Clause
// cknn-plan: plans a rigid-body SE(3) motion with PRRT* and writes what it found.
//
//   cknn-plan --scene builtin --time 30 --out out/plan
//   cknn-plan --scene Home.cfg --threads 2 --nn gnat --time 60 --seed 3 --out out/home
//   cknn-plan --scene Easy.cfg --threads 1 --samples 20000 --time 600 --simplify --out out/easy
//
// Exit status: 0 when a solution was found, 1 when none was, 2 for bad arguments or files.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cknn/planner/nn_index.hpp>
#include <cknn/planner/prrt_star.hpp>
#include <cknn/planner/scene.hpp>
#include <cknn/planner/simplify.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "command_line.hpp"
#ifdef CKNN_PLAN_HAVE_LOCKFREE
#include "nn_lockfree.hpp"
#endif

namespace fs = std::filesystem;
using namespace cknn::planner;

namespace {

struct arguments {
  std::string scene = "builtin";
  fs::path out = "out/plan";
  prrt_options options;
  bool no_plot = false, quiet = false, simplify = false, no_certify = false;
};

/// Fills a from the command line. Returns -1 to go on, else the exit status (0 after --help, 2
/// for a bad argument, with a message that names the option).
int parse(int argc, char** argv, arguments& a) {
  a.options.threads = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::string> names = nn_index_names();
#ifdef CKNN_PLAN_HAVE_LOCKFREE
  names.emplace_back("lockfree");
#endif
  std::string structures;
  for (const auto& n : names) structures += (structures.empty() ? "" : ", ") + n;
  CLI::App app{"cknn-plan: plans a rigid-body SE(3) motion with PRRT* and writes what it found.\n"
               "Exit status: 0 solved, 1 no solution, 2 bad arguments or files.",
               "cknn-plan"};
  // A later occurrence of an option wins, so scripts/demo.sh's defaults yield to the caller's.
  app.option_defaults()->always_capture_default()->multi_option_policy(CLI::MultiOptionPolicy::TakeLast);
  const CLI::Validator positive(
      [](std::string& text) {
        double v = 0;
        if (!CLI::detail::lexical_cast(text, v)) return "expects a number, got '" + text + "'";
        return v > 0 && std::isfinite(v) ? std::string() : "must be positive, got " + text;
      },
      "POSITIVE");
  const auto fraction = [](double lo_open) {
    return CLI::Validator(
        [lo_open](std::string& text) {
          double v = 0;
          if (!CLI::detail::lexical_cast(text, v)) return "expects a number, got '" + text + "'";
          const bool ok = (lo_open > 0 ? v > 0 : v >= 0) && v <= 1;
          return ok ? std::string() : std::string(lo_open > 0 ? "must be in (0, 1], got " : "must be in [0, 1], got ") + text;
        },
        lo_open > 0 ? "(0, 1]" : "[0, 1]");
  };
  app.add_option("--scene", a.scene, "OMPL.app problem file (.cfg), or 'builtin' for the built-in office");
  app.add_option("--threads", a.options.threads, "planning threads (default: all cores)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1024}));
  app.add_option("--time", a.options.time_limit, "seconds of planning")
      ->check(positive);
  app.add_option("--samples", a.options.max_samples,
                 "stop after this many samples in all threads, or at --time, whichever comes first (0: no limit)");
  app.add_option("--seed", a.options.seed, "random seed");
  app.add_option("--nn", a.options.nn, "nearest-neighbour structure: " + structures)
      ->check(CLI::IsMember(names));
  app.add_option("--alpha", a.options.weights.rotation, "rotation weight of the SE(3) metric")
      ->check(positive);
  app.add_option("--out", a.out, "output folder");
  app.add_option("--range", a.options.range_fraction, "steering range, fraction of the metric's extent")
      ->check(fraction(1));
  app.add_option("--resolution", a.options.resolution_fraction, "motion-check step, fraction of the extent")
      ->check(fraction(1));
  app.add_option("--goal-bias", a.options.goal_bias, "probability of sampling the goal")
      ->check(fraction(0));
  app.add_flag("--quick-first", a.options.quick_first,
               "until the first solution, rewire among MPT's k_rrg ln n nearest instead of OMPL's "
               "larger k: a sooner first solution, slightly dearer paths after it");
  app.add_flag("--r-nearest", a.options.r_nearest, "rewire within OMPL's shrinking ball instead of k-nearest");
  app.add_flag("--no-certify", a.no_certify,
               "link edges that pass the sampled check only (OMPL's semantics)");
  app.add_flag("--stop-on-solution", a.options.stop_on_solution,
               "stop at the first solution instead of optimising until --time");
  app.add_flag("--simplify", a.simplify,
               "also shortcut and smooth the path (every new motion checked, certified unless --no-certify)");
  app.add_flag("--no-plot", a.no_plot, "do not draw the pictures");
  app.add_flag("--quiet", a.quiet, "no progress lines");
  if (const int status = apps::parse_command_line(app, argc, argv, "cknn-plan"); status >= 0)
    return status;
  a.options.certify_edges = !a.no_certify;
#ifdef CKNN_PLAN_HAVE_LOCKFREE
  if (a.options.nn == "lockfree") a.options.make_nn = make_lockfree_index;
#endif
  return -1;
}

void write_or_fail(const fs::path& file, const std::string& text) {
  std::ofstream out(file);
  out << text;
  if (!out) throw std::runtime_error(file.string() + ": cannot write");
}

/// One state a line: x y z qx qy qz qw (OMPL.app's order).
void write_path(const fs::path& file, const std::vector<pose>& states) {
  std::ostringstream path;
  path << std::setprecision(12);
  for (const pose& p : states) {
    const auto& q = p.orientation.coeffs();  // Eigen stores (x, y, z, w)
    path << p.position.x() << ' ' << p.position.y() << ' ' << p.position.z() << ' ' << q.x() << ' ' << q.y() << ' '
         << q.z() << ' ' << q.w() << '\n';
  }
  write_or_fail(file, path.str());
}

std::string triangles_csv(const mesh& m) {
  std::ostringstream out;
  out << "x0,y0,z0,x1,y1,z1,x2,y2,z2\n" << std::setprecision(7);
  for (const auto& t : m.triangles)
    for (std::size_t k = 0; k < 3; ++k) {
      const auto& v = m.vertices[static_cast<std::size_t>(t[k])];
      out << v.x() << ',' << v.y() << ',' << v.z() << (k < 2 ? ',' : '\n');
    }
  return out.str();
}

void write_outputs(const arguments& a, const scene& s, const prrt_star& planner, const prrt_result& r,
                   const std::optional<std::vector<pose>>& simplified, double simplify_seconds) {
  std::ostringstream csv;
  csv << "time,best_cost,tree_size,samples\n" << std::setprecision(10);
  for (const auto& row : r.convergence) {
    csv << row.time << ',';
    if (std::isfinite(row.best_cost)) csv << row.best_cost;
    else csv << "inf";
    csv << ',' << row.tree_size << ',' << row.samples << '\n';
  }
  write_or_fail(a.out / "convergence.csv", csv.str());

  if (r.solved) write_path(a.out / "path.txt", r.path);
  if (simplified) write_path(a.out / "path_simplified.txt", *simplified);

  // Plot data: tree edges and environment triangles, top-down (x, y).
  std::ostringstream tree;
  tree << "x0,y0,x1,y1\n" << std::setprecision(7);
  for (const node* n : planner.nodes())
    if (const node* p = n->parent())
      tree << p->state.position.x() << ',' << p->state.position.y() << ',' << n->state.position.x() << ','
           << n->state.position.y() << '\n';
  write_or_fail(a.out / "tree.csv", tree.str());
  write_or_fail(a.out / "environment.csv", triangles_csv(s.environment));
  write_or_fail(a.out / "robot.csv", triangles_csv(s.robot));  // robot frame, for the 3D picture

  const time_split& sp = r.split;
  const double it = sp.iterations ? double(sp.iterations) : 1.0;
  const auto number = [](double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); };
  nlohmann::json js = {
      {"scene", s.name},
      {"nn", a.options.nn},
      {"threads", r.threads},
      {"seed", a.options.seed},
      {"time_limit_s", a.options.time_limit},
      {"max_samples", a.options.max_samples},
      {"elapsed_s", r.elapsed},
      {"alpha", a.options.weights.rotation},
      {"range", planner.range()},
      {"motion_resolution", planner.checker().resolution()},
      {"neighbours", a.options.r_nearest ? "r-nearest" : "k-nearest"},
      {"solved", r.solved},
      {"first_solution_s", r.first_solution_time < 0 ? nlohmann::json(nullptr) : nlohmann::json(r.first_solution_time)},
      {"first_solution_samples", r.first_solution_samples ? nlohmann::json(r.first_solution_samples) : nlohmann::json(nullptr)},
      {"best_cost", number(r.best_cost)},
      {"path_states", r.path.size()},
      {"samples", r.samples},
      {"tree_nodes", r.nodes},
      {"rewires", r.rewires},
      {"neighbours_searched", r.neighbours},
      {"quick_first", a.options.quick_first},
      {"cost_updates", r.cost_updates},
      {"certified_edges", a.options.certify_edges},
      {"state_checks", r.state_checks},
      {"distance_queries", r.distance_queries},
      {"cleared_poses", r.cleared_poses},
      {"per_iteration_us",
       {{"nn", double(sp.nn_ns) / it * 1e-3},
        {"lock_wait", double(sp.lock_wait_ns) / it * 1e-3},
        {"collision", double(sp.collision_ns) / it * 1e-3},
        {"other", double(sp.total_ns - sp.nn_ns - sp.lock_wait_ns - sp.collision_ns) / it * 1e-3},
        {"total", double(sp.total_ns) / it * 1e-3}}}};
  if (simplified) {
    js["simplified_cost"] = number(path_cost(planner.checker().weights(), *simplified));
    js["simplified_path_states"] = simplified->size();
    js["simplify_s"] = simplify_seconds;
  }
  write_or_fail(a.out / "stats.json", js.dump(2) + "\n");
}

/// Draws the pictures with Debian's matplotlib, when /usr/bin/python3 has it.
void plot(const fs::path& out) {
  const fs::path script = CKNN_PLOT_SCRIPT;
  if (!fs::exists("/usr/bin/python3") || !fs::exists(script)) {
    std::cout << "cknn-plan: no pictures (needs /usr/bin/python3 and " << script.string() << ")\n";
    return;
  }
  if (std::system("/usr/bin/python3 -c 'import matplotlib' >/dev/null 2>&1") != 0) {
    std::cout << "cknn-plan: no pictures (python3-matplotlib is not installed for /usr/bin/python3)\n";
    return;
  }
  const std::string cmd = "/usr/bin/python3 '" + script.string() + "' '" + out.string() + "'";
  if (std::system(cmd.c_str()) != 0) std::cout << "cknn-plan: the plot script failed (the data files are written)\n";
}

}  // namespace

int run(int argc, char** argv) {
  arguments a;
  if (const int status = parse(argc, argv, a); status >= 0) return status;
  scene s;
  try {
    s = a.scene == "builtin" ? builtin_scene() : load_scene(a.scene);
  } catch (const scene_error& e) {
    std::cerr << "cknn-plan: " << e.what() << "\n";
    return 2;
  }
  std::unique_ptr<prrt_star> planner;
  try {
    planner = std::make_unique<prrt_star>(s, a.options);
  } catch (const std::invalid_argument& e) {
    std::cerr << "cknn-plan: " << e.what() << "\n";
    return 2;
  }
  std::error_code ec;
  fs::create_directories(a.out, ec);
  if (ec || !fs::is_directory(a.out)) {
    std::cerr << "cknn-plan: " << a.out.string() << ": cannot create the output folder"
              << (ec ? ": " + ec.message() : "") << "\n";
    return 2;
  }

  std::cout << "cknn-plan: scene " << s.name << " (" << s.environment.triangles.size() << " + "
            << s.robot.triangles.size() << " triangles), " << planner->options().threads << " threads, nn "
            << a.options.nn << ", " << a.options.time_limit << " s, seed " << a.options.seed << "\n";
  const prrt_result r = planner->solve([&](const progress& p) {
    if (a.quiet) return;
    std::cout << std::fixed << std::setprecision(1) << "[" << std::setw(6) << p.elapsed << " s] samples "
              << p.samples << "  tree " << p.tree_size << "  best "
              << (std::isfinite(p.best_cost) ? std::to_string(p.best_cost) : std::string("none")) << "\n"
              << std::defaultfloat << std::flush;
  });
  std::optional<std::vector<pose>> simplified;
  double simplify_seconds = 0;
  if (a.simplify && r.solved) {
    simplify_options so;
    so.seed = a.options.seed;
    so.certify = a.options.certify_edges;
    so.max_segment = planner->range();
    const auto t0 = std::chrono::steady_clock::now();
    simplified = simplify_path(planner->checker(), r.path, so);
    simplify_seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  try {
    write_outputs(a, s, *planner, r, simplified, simplify_seconds);
  } catch (const std::runtime_error& e) {
    std::cerr << "cknn-plan: " << e.what() << "\n";
    return 2;
  }
  for (const char* png : {"convergence.png", "scene.png", "scene3d.png"}) fs::remove(a.out / png, ec);  // no stale pictures
  if (!a.no_plot) plot(a.out);

  const double it = r.split.iterations ? double(r.split.iterations) : 1.0;
  std::cout << std::setprecision(6) << "cknn-plan: " << (r.solved ? "solved" : "no solution") << " after "
            << r.elapsed << " s: " << r.samples << " samples, " << r.nodes << " nodes";
  if (r.solved)
    std::cout << ", first solution at " << r.first_solution_time << " s, best cost " << r.best_cost << " ("
              << r.path.size() << " states)";
  if (simplified)
    std::cout << "\ncknn-plan: simplified in " << simplify_seconds << " s to cost "
              << path_cost(planner->checker().weights(), *simplified) << " (" << simplified->size() << " states)";
  std::cout << "\ncknn-plan: per iteration " << double(r.split.total_ns) / it * 1e-3 << " us: nn "
            << double(r.split.nn_ns) / it * 1e-3 << ", lock wait " << double(r.split.lock_wait_ns) / it * 1e-3
            << ", collision " << double(r.split.collision_ns) / it * 1e-3 << "\n";
  std::cout << "cknn-plan: outputs in " << fs::absolute(a.out).string() << " (convergence.csv"
            << (r.solved ? ", path.txt" : "") << (simplified ? ", path_simplified.txt" : "")
            << ", stats.json, tree.csv, environment.csv, robot.csv"
            << (fs::exists(a.out / "convergence.png") ? ", convergence.png, scene.png" : "")
            << (fs::exists(a.out / "scene3d.png") ? ", scene3d.png" : "") << ")\n";
  return r.solved ? 0 : 1;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {  // e.g. std::bad_alloc: report, never crash
    std::cerr << "cknn-plan: error: " << e.what() << "\n";
    return 2;
  }
}
