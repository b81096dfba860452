// cknn-plan: plans a rigid-body SE(3) motion with PRRT* and writes what it found.
//
//   cknn-plan --scene builtin --time 30 --out out/plan
//   cknn-plan --scene Home.cfg --threads 2 --nn gnat --time 60 --seed 3 --out out/home
//
// Exit status: 0 when a solution was found, 1 when none was, 2 for bad arguments or files.
#include <cknn/planner/prrt_star.hpp>
#include <cknn/planner/scene.hpp>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

namespace fs = std::filesystem;
using namespace cknn::planner;

namespace {

struct usage_error : std::runtime_error {
  using std::runtime_error::runtime_error;
};

const char* usage_text =
    "usage: cknn-plan [options]\n"
    "  --scene FILE.cfg|builtin   OMPL.app problem file, or the built-in office (default builtin)\n"
    "  --threads T                planning threads (default: all cores)\n"
    "  --time S                   seconds of planning (default 10)\n"
    "  --seed N                   random seed (default 1)\n"
    "  --nn NAME                  nearest-neighbour structure: cknn (default), cknn-locked, linear, gnat"
#ifdef CKNN_PLANNER_HAVE_LOCKFREE
    ", lockfree"
#endif
    "\n"
    "  --alpha W                  rotation weight of the SE(3) metric (default 100)\n"
    "  --out DIR                  output folder (default out/plan)\n"
    "  --range F                  steering range, fraction of the metric's extent (default 0.2)\n"
    "  --resolution F             motion-check step, fraction of the extent (default 0.01)\n"
    "  --goal-bias P              probability of sampling the goal (default 0.05)\n"
    "  --r-nearest                rewire within OMPL's shrinking ball instead of k-nearest\n"
    "  --no-certify               link edges that pass the sampled check only (OMPL's semantics)\n"
    "  --stop-on-solution         stop at the first solution instead of optimising until --time\n"
    "  --no-plot                  do not draw the pictures\n"
    "  --quiet                    no progress lines\n";

double parse_number(const std::string& flag, const std::string& text) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || errno == ERANGE || !std::isfinite(v))
    throw usage_error(flag + " expects a number, got '" + text + "'");
  return v;
}

std::uint64_t parse_count(const std::string& flag, const std::string& text) {
  if (text.empty() || text.find_first_not_of("0123456789") != std::string::npos)
    throw usage_error(flag + " expects a non-negative integer, got '" + text + "'");
  errno = 0;
  const unsigned long long v = std::strtoull(text.c_str(), nullptr, 10);
  if (errno == ERANGE) throw usage_error(flag + " value '" + text + "' is too large");
  return v;
}

struct arguments {
  std::string scene = "builtin";
  fs::path out = "out/plan";
  prrt_options options;
  bool plot = true, quiet = false;
};

arguments parse(int argc, char** argv) {
  arguments a;
  a.options.threads = std::max(1u, std::thread::hardware_concurrency());
  for (int i = 1; i < argc; ++i) {
    const std::string flag = argv[i];
    if (flag == "--help" || flag == "-h") {
      std::cout << usage_text;
      std::exit(0);
    }
    if (flag == "--r-nearest") { a.options.r_nearest = true; continue; }
    if (flag == "--no-plot") { a.plot = false; continue; }
    if (flag == "--no-certify") { a.options.certify_edges = false; continue; }
    if (flag == "--stop-on-solution") { a.options.stop_on_solution = true; continue; }
    if (flag == "--quiet") { a.quiet = true; continue; }
    if (i + 1 >= argc) throw usage_error("unknown option or missing value: '" + flag + "'");
    const std::string value = argv[++i];
    if (flag == "--scene") a.scene = value;
    else if (flag == "--out") a.out = value;
    else if (flag == "--nn") a.options.nn = value;
    else if (flag == "--threads") {
      a.options.threads = parse_count(flag, value);
      if (a.options.threads < 1 || a.options.threads > 1024) throw usage_error("--threads must be in [1, 1024], got " + value);
    } else if (flag == "--time") {
      a.options.time_limit = parse_number(flag, value);
      if (!(a.options.time_limit > 0)) throw usage_error("--time must be positive, got " + value);
    } else if (flag == "--seed") a.options.seed = parse_count(flag, value);
    else if (flag == "--alpha") {
      a.options.weights.rotation = parse_number(flag, value);
      if (!(a.options.weights.rotation > 0)) throw usage_error("--alpha must be positive, got " + value);
    } else if (flag == "--range") a.options.range_fraction = parse_number(flag, value);
    else if (flag == "--resolution") a.options.resolution_fraction = parse_number(flag, value);
    else if (flag == "--goal-bias") a.options.goal_bias = parse_number(flag, value);
    else throw usage_error("unknown option '" + flag + "'");
  }
  return a;
}

std::string json_number(double v) {
  if (!std::isfinite(v)) return "null";
  std::ostringstream s;
  s << std::setprecision(10) << v;
  return s.str();
}

std::string json_string(const std::string& v) {
  std::string out = "\"";
  for (char c : v) {
    if (c == '"' || c == '\\') out += '\\';
    if (static_cast<unsigned char>(c) < 0x20) continue;
    out += c;
  }
  return out + "\"";
}

void write_or_fail(const fs::path& file, const std::string& text) {
  std::ofstream out(file);
  out << text;
  if (!out) throw std::runtime_error(file.string() + ": cannot write");
}

void write_outputs(const arguments& a, const scene& s, const prrt_star& planner, const prrt_result& r) {
  std::ostringstream csv;
  csv << "time,best_cost,tree_size,samples\n" << std::setprecision(10);
  for (const auto& row : r.convergence)
    csv << row.time << ',' << (std::isfinite(row.best_cost) ? json_number(row.best_cost) : "inf") << ','
        << row.tree_size << ',' << row.samples << '\n';
  write_or_fail(a.out / "convergence.csv", csv.str());

  if (r.solved) {
    std::ostringstream path;
    path << std::setprecision(12);
    for (const pose& p : r.path) {
      const auto& q = p.orientation.coeffs();  // Eigen stores (x, y, z, w): OMPL.app's order
      path << p.position.x() << ' ' << p.position.y() << ' ' << p.position.z() << ' ' << q.x() << ' ' << q.y() << ' '
           << q.z() << ' ' << q.w() << '\n';
    }
    write_or_fail(a.out / "path.txt", path.str());
  }

  // Plot data: tree edges and environment triangles, top-down (x, y).
  std::ostringstream tree;
  tree << "x0,y0,x1,y1\n" << std::setprecision(7);
  for (const node* n : planner.nodes())
    if (const node* p = n->parent())
      tree << p->state.position.x() << ',' << p->state.position.y() << ',' << n->state.position.x() << ','
           << n->state.position.y() << '\n';
  write_or_fail(a.out / "tree.csv", tree.str());
  std::ostringstream env;
  env << "x0,y0,z0,x1,y1,z1,x2,y2,z2\n" << std::setprecision(7);
  for (const auto& t : s.environment.triangles) {
    for (int k = 0; k < 3; ++k) {
      const auto& v = s.environment.vertices[static_cast<std::size_t>(t[static_cast<std::size_t>(k)])];
      env << v.x() << ',' << v.y() << ',' << v.z() << (k < 2 ? ',' : '\n');
    }
  }
  write_or_fail(a.out / "environment.csv", env.str());

  const time_split& sp = r.split;
  const double it = sp.iterations ? double(sp.iterations) : 1.0;
  std::ostringstream js;
  js << "{\n"
     << "  \"scene\": " << json_string(s.name) << ",\n"
     << "  \"nn\": " << json_string(a.options.nn) << ",\n"
     << "  \"threads\": " << r.threads << ",\n"
     << "  \"seed\": " << a.options.seed << ",\n"
     << "  \"time_limit_s\": " << json_number(a.options.time_limit) << ",\n"
     << "  \"elapsed_s\": " << json_number(r.elapsed) << ",\n"
     << "  \"alpha\": " << json_number(a.options.weights.rotation) << ",\n"
     << "  \"range\": " << json_number(planner.range()) << ",\n"
     << "  \"motion_resolution\": " << json_number(planner.checker().resolution()) << ",\n"
     << "  \"neighbours\": " << json_string(a.options.r_nearest ? "r-nearest" : "k-nearest") << ",\n"
     << "  \"solved\": " << (r.solved ? "true" : "false") << ",\n"
     << "  \"first_solution_s\": " << (r.first_solution_time < 0 ? "null" : json_number(r.first_solution_time)) << ",\n"
     << "  \"best_cost\": " << json_number(r.best_cost) << ",\n"
     << "  \"path_states\": " << r.path.size() << ",\n"
     << "  \"samples\": " << r.samples << ",\n"
     << "  \"tree_nodes\": " << r.nodes << ",\n"
     << "  \"rewires\": " << r.rewires << ",\n"
     << "  \"cost_updates\": " << r.cost_updates << ",\n"
     << "  \"certified_edges\": " << (a.options.certify_edges ? "true" : "false") << ",\n"
     << "  \"state_checks\": " << r.state_checks << ",\n"
     << "  \"distance_queries\": " << r.distance_queries << ",\n"
     << "  \"per_iteration_us\": {\"nn\": " << json_number(double(sp.nn_ns) / it * 1e-3)
     << ", \"lock_wait\": " << json_number(double(sp.lock_wait_ns) / it * 1e-3)
     << ", \"collision\": " << json_number(double(sp.collision_ns) / it * 1e-3)
     << ", \"other\": " << json_number(double(sp.total_ns - sp.nn_ns - sp.lock_wait_ns - sp.collision_ns) / it * 1e-3)
     << ", \"total\": " << json_number(double(sp.total_ns) / it * 1e-3) << "}\n"
     << "}\n";
  write_or_fail(a.out / "stats.json", js.str());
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
  try {
    a = parse(argc, argv);
  } catch (const usage_error& e) {
    std::cerr << "cknn-plan: " << e.what() << "\n" << usage_text;
    return 2;
  }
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
  try {
    write_outputs(a, s, *planner, r);
  } catch (const std::runtime_error& e) {
    std::cerr << "cknn-plan: " << e.what() << "\n";
    return 2;
  }
  for (const char* png : {"convergence.png", "scene.png"}) fs::remove(a.out / png, ec);  // no stale pictures
  if (a.plot) plot(a.out);

  const double it = r.split.iterations ? double(r.split.iterations) : 1.0;
  std::cout << std::setprecision(6) << "cknn-plan: " << (r.solved ? "solved" : "no solution") << " after "
            << r.elapsed << " s: " << r.samples << " samples, " << r.nodes << " nodes";
  if (r.solved)
    std::cout << ", first solution at " << r.first_solution_time << " s, best cost " << r.best_cost << " ("
              << r.path.size() << " states)";
  std::cout << "\ncknn-plan: per iteration " << double(r.split.total_ns) / it * 1e-3 << " us: nn "
            << double(r.split.nn_ns) / it * 1e-3 << ", lock wait " << double(r.split.lock_wait_ns) / it * 1e-3
            << ", collision " << double(r.split.collision_ns) / it * 1e-3 << "\n";
  std::cout << "cknn-plan: outputs in " << fs::absolute(a.out).string() << " (convergence.csv"
            << (r.solved ? ", path.txt" : "") << ", stats.json, tree.csv, environment.csv"
            << (fs::exists(a.out / "convergence.png") ? ", convergence.png, scene.png" : "") << ")\n";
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
