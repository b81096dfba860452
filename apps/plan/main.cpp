// SPDX-License-Identifier: BSD-3-Clause
// cknn-plan: plans a rigid-body SE(3) motion with PRRT* and writes what it found.
//
//   cknn-plan --scene builtin --time 30 --out out/plan
//   cknn-plan --scene Home.cfg --threads 2 --nn gnat --time 60 --seed 3 --out out/home
//   cknn-plan --scene Easy.cfg --threads 1 --samples 20000 --time 600 --simplify --out out/easy
//   cknn-plan --robot robot.stl --env room.obj --start 1,2,0.5,1,0,0,0 --goal 9,8,0.5,1,0,0,0
//   cknn-plan --scene Home.cfg --runs 50 --time 30 --ompl-log home.log --out out/home
//
// Exit status: 0 when every run found a solution, 1 when one did not, 2 for bad arguments or
// files.
#include <CLI/CLI.hpp>
#include <chrono>
#include <cknn/planner/collision.hpp>
#include <cknn/planner/nn_index.hpp>
#include <cknn/planner/prrt_star.hpp>
#include <cknn/planner/scene.hpp>
#include <cknn/planner/simplify.hpp>
#include <cmath>
#include <cstdlib>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <tuple>
#include <vector>

#include "command_line.hpp"
#include "ompl_log.hpp"
#include "pose_text.hpp"
#ifdef CKNN_PLAN_HAVE_LOCKFREE
#include "nn_lockfree.hpp"
#endif

namespace fs = std::filesystem;
using namespace cknn::planner;

namespace {

struct arguments {
  std::string scene = "builtin";
  // --robot/--env/--start/--goal/--bounds: a scene from meshes; spec is filled when robot is set.
  std::string robot, environment, start, goal, bounds;
  scene_spec spec;
  fs::path out = "out/plan";
  fs::path ompl_log;
  std::size_t runs = 1;
  prrt_options options;
  bool no_plot = false, quiet = false, simplify = false, no_certify = false;
  std::string certify = "path";
  std::string command_line;  // argv joined, for the OMPL log's setup text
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
  CLI::App app{
      "cknn-plan: plans a rigid-body SE(3) motion with PRRT* and writes what it found.\n"
      "Exit status: 0 solved, 1 no solution, 2 bad arguments or files.",
      "cknn-plan"};
  // A later occurrence of an option wins, so scripts/demo.sh's defaults yield to the caller's.
  app.option_defaults()->always_capture_default()->multi_option_policy(
      CLI::MultiOptionPolicy::TakeLast);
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
          return ok ? std::string()
                    : std::string(lo_open > 0 ? "must be in (0, 1], got "
                                              : "must be in [0, 1], got ") +
                          text;
        },
        lo_open > 0 ? "(0, 1]" : "[0, 1]");
  };
  const CLI::Validator pose_text(
      [](std::string& text) {
        pose p;
        return apps::parse_pose(text, p);
      },
      "x,y,z,qw,qx,qy,qz");
  const CLI::Validator bounds_text(
      [](std::string& text) {
        Eigen::AlignedBox3d b;
        return apps::parse_bounds(text, b);
      },
      "xmin,ymin,zmin,xmax,ymax,zmax");
  CLI::Option* scene_option = app.add_option(
      "--scene", a.scene, "OMPL.app problem file (.cfg), or 'builtin' for the built-in office");
  CLI::Option* robot = app.add_option(
      "--robot", a.robot,
      "robot mesh file (any format assimp reads: COLLADA, OBJ, STL, PLY, ...); with --env, "
      "--start and --goal instead of --scene");
  CLI::Option* environment = app.add_option("--env", a.environment, "environment mesh file");
  CLI::Option* start =
      app.add_option(
             "--start", a.start,
             "start pose of the robot's reference point (its mean vertex): x,y,z,qw,qx,qy,qz")
          ->check(pose_text);
  CLI::Option* goal = app.add_option("--goal", a.goal, "goal pose, as --start")->check(pose_text);
  CLI::Option* bounds = app.add_option("--bounds", a.bounds,
                                       "position bounds xmin,ymin,zmin,xmax,ymax,zmax (default: "
                                       "the environment's bounding box "
                                       "grown on every side by the robot's radius)")
                            ->check(bounds_text);
  for (CLI::Option* o : {robot, environment, start, goal, bounds}) o->excludes(scene_option);
  robot->needs(environment)->needs(start)->needs(goal);
  for (CLI::Option* o : {environment, start, goal, bounds}) o->needs(robot);
  app.add_option("--runs", a.runs,
                 "solve this many times, seeded --seed, --seed + 1, ...; the output folder "
                 "describes the first run, --ompl-log all of them")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1000000}));
  app.add_option("--ompl-log", a.ompl_log,
                 "also write the runs to this file as an OMPL benchmark log (the format of "
                 "ompl::tools::Benchmark, for ompl_benchmark_statistics.py and Planner Arena)");
  app.add_option("--threads", a.options.threads, "planning threads (default: all cores)")
      ->check(CLI::Range(std::size_t{1}, std::size_t{1024}));
  app.add_option("--time", a.options.time_limit, "seconds of planning")->check(positive);
  app.add_option("--samples", a.options.max_samples,
                 "stop after this many samples in all threads, or at --time, whichever comes first "
                 "(0: no limit)");
  app.add_option("--seed", a.options.seed, "random seed");
  app.add_option("--nn", a.options.nn, "nearest-neighbour structure: " + structures)
      ->check(CLI::IsMember(names));
  app.add_option("--alpha", a.options.weights.rotation,
                 "rotation weight of the SE(3) metric (100 suits OMPL.app's scenes, hundreds of "
                 "units across; for a smaller scene, about its size)")
      ->check(positive);
  app.add_option("--out", a.out, "output folder");
  app.add_option("--range", a.options.range_fraction,
                 "steering range, fraction of the metric's extent")
      ->check(fraction(1));
  app.add_option("--resolution", a.options.resolution_fraction,
                 "motion-check step, fraction of the extent")
      ->check(fraction(1));
  app.add_option("--goal-bias", a.options.goal_bias, "probability of sampling the goal")
      ->check(fraction(0));
  app.add_flag("--quick-first", a.options.quick_first,
               "until the first solution, rewire among MPT's k_rrg ln n nearest instead of OMPL's "
               "larger k: a sooner first solution, slightly dearer paths after it");
  app.add_flag("--r-nearest", a.options.r_nearest,
               "rewire within OMPL's shrinking ball instead of k-nearest");
  app.add_option("--certify", a.certify,
                 "what is certified continuous besides the sampled check: the returned path "
                 "(at the floor each motion needs), every linked edge (at a fixed floor, which "
                 "narrow passages fail), or none (OMPL's semantics)")
      ->check(CLI::IsMember({"path", "edges", "none"}));
  app.add_flag("--no-certify", a.no_certify, "the same as --certify none");
  app.add_flag("--nearest-only", a.options.nearest_only,
               "drop a sample whose motion from the nearest node is blocked, as OMPL's RRT* "
               "does, instead of trying its other neighbours as parents");
  app.add_flag("--stop-on-solution", a.options.stop_on_solution,
               "stop at the first solution (with --certify path, the first whose path "
               "certifies) instead of optimising until --time");
  app.add_flag("--simplify", a.simplify,
               "also shortcut and smooth the path (every new motion checked, and certified "
               "unless --certify none)");
  app.add_flag("--no-plot", a.no_plot, "do not draw the pictures");
  app.add_flag("--quiet", a.quiet, "no progress lines");
  if (const int status = apps::parse_command_line(app, argc, argv, "cknn-plan"); status >= 0)
    return status;
  if (a.no_certify) a.certify = "none";
  a.options.certify = a.certify == "none"    ? certify_mode::none
                      : a.certify == "edges" ? certify_mode::edges
                                             : certify_mode::path;
  if (!a.robot.empty()) {
    a.spec.name = fs::path(a.environment).stem().string();
    a.spec.robot = a.robot;
    a.spec.environment = a.environment;
    apps::parse_pose(a.start, a.spec.start);  // checked by the validators above
    apps::parse_pose(a.goal, a.spec.goal);
    if (!a.bounds.empty()) apps::parse_bounds(a.bounds, a.spec.bounds);
  }
  for (int i = 0; i < argc; ++i) {
    const std::string arg = argv[i];
    a.command_line +=
        (i ? " " : "") + (arg.find_first_of(" \t'\"") == std::string::npos ? arg : "'" + arg + "'");
  }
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
    path << p.position.x() << ' ' << p.position.y() << ' ' << p.position.z() << ' ' << q.x() << ' '
         << q.y() << ' ' << q.z() << ' ' << q.w() << '\n';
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

void write_outputs(const arguments& a, const scene& s, const prrt_star& planner,
                   const prrt_result& r, const std::optional<std::vector<pose>>& simplified,
                   double simplify_seconds) {
  std::ostringstream csv;
  csv << "time,best_cost,tree_size,samples\n" << std::setprecision(10);
  for (const auto& row : r.convergence) {
    csv << row.time << ',';
    if (std::isfinite(row.best_cost))
      csv << row.best_cost;
    else
      csv << "inf";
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
      tree << p->state.position.x() << ',' << p->state.position.y() << ',' << n->state.position.x()
           << ',' << n->state.position.y() << '\n';
  write_or_fail(a.out / "tree.csv", tree.str());
  write_or_fail(a.out / "environment.csv", triangles_csv(s.environment));
  write_or_fail(a.out / "robot.csv", triangles_csv(s.robot));  // robot frame, for the 3D picture

  const time_split& sp = r.split;
  const double it = sp.iterations ? double(sp.iterations) : 1.0;
  const auto number = [](double v) {
    return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr);
  };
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
      {"first_solution_s",
       r.first_solution_time < 0 ? nlohmann::json(nullptr) : nlohmann::json(r.first_solution_time)},
      {"first_solution_samples", r.first_solution_samples ? nlohmann::json(r.first_solution_samples)
                                                          : nlohmann::json(nullptr)},
      {"best_cost", number(r.best_cost)},
      {"path_states", r.path.size()},
      {"samples", r.samples},
      {"tree_nodes", r.nodes},
      {"rewires", r.rewires},
      {"neighbours_searched", r.neighbours},
      {"quick_first", a.options.quick_first},
      {"nearest_only", a.options.nearest_only},
      {"cost_updates", r.cost_updates},
      {"certify", a.certify},
      {"path_certified", r.path_certified},
      {"path_certification_floor", r.path_floor},
      {"path_repairs", r.path_repairs},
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
    std::cout
        << "cknn-plan: no pictures (python3-matplotlib is not installed for /usr/bin/python3)\n";
    return;
  }
  const std::string cmd = "/usr/bin/python3 '" + script.string() + "' '" + out.string() + "'";
  if (std::system(cmd.c_str()) != 0)
    std::cout << "cknn-plan: the plot script failed (the data files are written)\n";
}

/// Why prrt_star rejected a mesh scene whose start and goal lie in its bounds: the option whose
/// pose puts the robot in collision ("" if neither does).
std::string collision_problem(const arguments& a, const scene& s) {
  const collision_checker checker{s, a.options.weights, a.options.resolution_fraction};
  auto ctx = checker.make_context();
  for (const auto& [name, text, p] :
       {std::tuple{"--start", a.start, s.start}, std::tuple{"--goal", a.goal, s.goal}})
    if (!checker.valid(ctx, p))
      return std::string(name) + " " + text + ": the robot collides with the environment there";
  return {};
}

/// The problem and the command line, for the OMPL log's setup text; ends with a newline.
std::string setup_text(const arguments& a, const scene& s) {
  std::ostringstream out;
  out << std::setprecision(10);
  const auto pose_line = [&out](const char* name, const pose& p) {
    const auto& q = p.orientation;
    out << name << ": " << p.position.x() << ',' << p.position.y() << ',' << p.position.z() << ','
        << q.w() << ',' << q.x() << ',' << q.y() << ',' << q.z() << " (x,y,z,qw,qx,qy,qz)\n";
  };
  out << "planner: PRRT* (cknn-plan, cknn " << CKNN_VERSION << ")\n"
      << "scene: " << s.name << ", "
      << (!a.robot.empty()       ? "robot " + a.robot + " in environment " + a.environment
          : a.scene == "builtin" ? std::string("the built-in office")
                                 : "problem file " + a.scene)
      << "\nrobot triangles: " << s.robot.triangles.size()
      << "\nenvironment triangles: " << s.environment.triangles.size() << "\nbounds: ("
      << s.bounds.min().x() << ',' << s.bounds.min().y() << ',' << s.bounds.min().z() << ")..("
      << s.bounds.max().x() << ',' << s.bounds.max().y() << ',' << s.bounds.max().z() << ")\n";
  pose_line("start", s.start);
  pose_line("goal", s.goal);
  out << "command line: " << a.command_line << "\n";
  return out.str();
}

/// The planner's settings, as the OMPL log's common properties.
std::vector<std::pair<std::string, std::string>> settings(const arguments& a,
                                                          const prrt_star& planner) {
  const prrt_options& o = planner.options();
  const std::map<std::string, std::string> m = {
      {"certify", a.certify},
      {"goal_bias", apps::log_number(o.goal_bias)},
      {"longest_valid_segment_fraction", apps::log_number(o.resolution_fraction)},
      {"max_samples", std::to_string(o.max_samples)},
      {"nearest_neighbors", o.nn},
      {"quick_first", o.quick_first ? "1" : "0"},
      {"nearest_only", o.nearest_only ? "1" : "0"},
      {"range", apps::log_number(planner.range())},
      {"rewire_factor", apps::log_number(o.rewire_factor)},
      {"rotation_weight", apps::log_number(o.weights.rotation)},
      {"simplify", a.simplify ? "1" : "0"},
      {"stop_on_solution", o.stop_on_solution ? "1" : "0"},
      {"threads", std::to_string(o.threads)},
      {"use_k_nearest", o.r_nearest ? "0" : "1"}};
  return {m.begin(), m.end()};
}

std::string local_time_now() {
  const std::time_t now = std::time(nullptr);
  std::tm local{};
  localtime_r(&now, &local);
  char text[32];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%S", &local);
  return text;
}

}  // namespace

int run(int argc, char** argv) {
  arguments a;
  if (const int status = parse(argc, argv, a); status >= 0) return status;
  scene s;
  try {
    s = !a.robot.empty()       ? make_scene(a.spec)
        : a.scene == "builtin" ? builtin_scene()
                               : load_scene(a.scene);
  } catch (const scene_error& e) {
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
  std::ofstream log;
  if (!a.ompl_log.empty()) {
    log.open(a.ompl_log);
    if (!log) {
      std::cerr << "cknn-plan: " << a.ompl_log.string() << ": cannot write the OMPL log\n";
      return 2;
    }
  }

  apps::ompl_experiment experiment;
  experiment.name = s.name;
  experiment.version = CKNN_VERSION;
  experiment.host = apps::host_name();
  experiment.cpu = apps::cpu_description();
  experiment.start_time = local_time_now();
  experiment.setup = setup_text(a, s);
  experiment.seed = a.options.seed;
  experiment.time_limit = a.options.time_limit;
  const auto experiment_start = std::chrono::steady_clock::now();
  bool all_solved = true, first_simplified = false;
  for (std::size_t i = 0; i < a.runs; ++i) {
    prrt_options options = a.options;
    options.seed = a.options.seed + i;
    apps::ompl_run record;
    record.seed = options.seed;
    const double memory_before = apps::resident_mb();
    std::unique_ptr<prrt_star> planner;
    try {
      planner = std::make_unique<prrt_star>(s, options);
    } catch (const std::invalid_argument& e) {
      const std::string why = a.robot.empty() ? "" : collision_problem(a, s);
      std::cerr << "cknn-plan: " << (why.empty() ? e.what() : why) << "\n";
      return 2;
    }
    if (i == 0) {
      experiment.settings = settings(a, *planner);
      std::cout << "cknn-plan: scene " << s.name << " (" << s.environment.triangles.size() << " + "
                << s.robot.triangles.size() << " triangles), " << planner->options().threads
                << " threads, nn " << a.options.nn << ", " << a.options.time_limit << " s, seed "
                << a.options.seed << (a.runs > 1 ? ", " + std::to_string(a.runs) + " runs" : "")
                << "\n";
    }
    const std::string run_name = a.runs > 1 ? "run " + std::to_string(i + 1) + " (seed " +
                                                  std::to_string(options.seed) + ") "
                                            : "";
    const prrt_result r = planner->solve([&](const progress& p) {
      if (a.quiet) return;
      std::cout << std::fixed << std::setprecision(1) << "[" << std::setw(6) << p.elapsed
                << " s] samples " << p.samples << "  tree " << p.tree_size << "  best "
                << (std::isfinite(p.best_cost) ? std::to_string(p.best_cost) : std::string("none"))
                << "\n"
                << std::defaultfloat << std::flush;
    });
    record.memory_mb = std::max(0.0, apps::resident_mb() - memory_before);
    all_solved = all_solved && r.solved;
    std::optional<std::vector<pose>> simplified;
    if (a.simplify && r.solved) {
      simplify_options so;
      so.seed = options.seed;
      so.certify = a.options.certify != certify_mode::none;
      so.max_segment = planner->range();
      const auto t0 = std::chrono::steady_clock::now();
      simplified = simplify_path(planner->checker(), r.path, so);
      record.simplify_seconds =
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      record.simplified_cost = path_cost(planner->checker().weights(), *simplified);
      record.simplified_states = simplified->size();
    }
    if (i == 0) {
      try {
        write_outputs(a, s, *planner, r, simplified, record.simplify_seconds);
      } catch (const std::runtime_error& e) {
        std::cerr << "cknn-plan: " << e.what() << "\n";
        return 2;
      }
      for (const char* png : {"convergence.png", "scene.png", "scene3d.png"})
        fs::remove(a.out / png, ec);  // no stale pictures
      if (!a.no_plot) plot(a.out);
      first_simplified = simplified.has_value();
    }

    const double it = r.split.iterations ? double(r.split.iterations) : 1.0;
    std::cout << std::setprecision(6) << "cknn-plan: " << run_name
              << (r.solved ? "solved" : "no solution") << " after " << r.elapsed
              << " s: " << r.samples << " samples, " << r.nodes << " nodes";
    if (r.solved)
      std::cout << ", first solution at " << r.first_solution_time << " s, best cost "
                << r.best_cost << " (" << r.path.size() << " states)";
    if (simplified)
      std::cout << "\ncknn-plan: " << run_name << "simplified in " << record.simplify_seconds
                << " s to cost " << *record.simplified_cost << " (" << simplified->size()
                << " states)";
    std::cout << "\ncknn-plan: " << run_name << "per iteration "
              << double(r.split.total_ns) / it * 1e-3 << " us: nn "
              << double(r.split.nn_ns) / it * 1e-3 << ", lock wait "
              << double(r.split.lock_wait_ns) / it * 1e-3 << ", collision "
              << double(r.split.collision_ns) / it * 1e-3 << "\n";
    record.result = r;
    experiment.runs.push_back(std::move(record));
  }
  experiment.total_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - experiment_start).count();
  if (log.is_open()) {
    apps::write_ompl_log(log, experiment);
    log.close();
    if (!log) {
      std::cerr << "cknn-plan: " << a.ompl_log.string() << ": cannot write the OMPL log\n";
      return 2;
    }
  }
  const bool solved = experiment.runs.front().result.solved;
  std::cout << "cknn-plan: outputs in " << fs::absolute(a.out).string() << " (convergence.csv"
            << (solved ? ", path.txt" : "") << (first_simplified ? ", path_simplified.txt" : "")
            << ", stats.json, tree.csv, environment.csv, robot.csv"
            << (fs::exists(a.out / "convergence.png") ? ", convergence.png, scene.png" : "")
            << (fs::exists(a.out / "scene3d.png") ? ", scene3d.png" : "") << ")";
  if (a.runs > 1) std::cout << " for run 1";
  if (!a.ompl_log.empty())
    std::cout << "; OMPL log of " << a.runs << " run" << (a.runs > 1 ? "s" : "") << " in "
              << fs::absolute(a.ompl_log).string();
  std::cout << "\n";
  return all_solved ? 0 : 1;
}

int main(int argc, char** argv) {
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {  // e.g. std::bad_alloc: report, never crash
    std::cerr << "cknn-plan: error: " << e.what() << "\n";
    return 2;
  }
}
