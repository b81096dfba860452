// cknn-plan-ompl: OMPL's own single-threaded RRT* (ompl::geometric::RRTstar through SimpleSetup,
// its default GNAT) on the same scene, metric and collision checker as cknn-plan, for the
// comparison in docs/planner.md (scripts/compare_ompl.sh).
//
//   cknn-plan-ompl --scene Home.cfg --time 60 --seed 3 --out out/ompl_home_3
//
// Same problem as cknn-plan --no-certify: SE(3) with subspace weights (1, alpha), so OMPL's
// distance, path-length cost, maximum extent, 1% motion resolution, 0.2-extent range and 0.05 goal
// bias all equal cknn-plan's; states are checked by the same FCL checker. Writes DIR/convergence.csv
// (time, best cost at every improvement) and DIR/stats.json. Exit status: 0 solved, 1 not, 2 bad
// arguments or files.
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/SE3StateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <chrono>
#include <cknn/planner/collision.hpp>
#include <cknn/planner/scene.hpp>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>
#include <vector>

namespace ob = ompl::base;
namespace og = ompl::geometric;
namespace fs = std::filesystem;
using namespace cknn::planner;

namespace {

pose to_pose(const ob::State* s) {
  const auto* st = s->as<ob::SE3StateSpace::StateType>();
  pose p;
  p.position = {st->getX(), st->getY(), st->getZ()};
  const auto& r = st->rotation();
  p.orientation = Eigen::Quaterniond(r.w, r.x, r.y, r.z);  // Eigen's constructor: (w, x, y, z)
  return p;
}

void set_state(ob::ScopedState<ob::SE3StateSpace>& s, const pose& p) {
  s->setXYZ(p.position.x(), p.position.y(), p.position.z());
  s->rotation().x = p.orientation.x();
  s->rotation().y = p.orientation.y();
  s->rotation().z = p.orientation.z();
  s->rotation().w = p.orientation.w();
}

int fail(const std::string& what) {
  std::cerr << "cknn-plan-ompl: " << what << "\n"
            << "usage: cknn-plan-ompl --scene FILE.cfg|builtin [--time S] [--seed N] [--alpha W] [--out DIR]\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scene_arg = "builtin";
  double time_limit = 10, alpha = 100;
  unsigned long seed = 1;
  fs::path out = "out/ompl";
  for (int i = 1; i < argc; i += 2) {
    const std::string flag = argv[i];
    if (i + 1 >= argc) return fail("missing value for '" + flag + "'");
    const std::string value = argv[i + 1];
    char* end = nullptr;
    if (flag == "--scene") scene_arg = value;
    else if (flag == "--out") out = value;
    else if (flag == "--time") time_limit = std::strtod(value.c_str(), &end);
    else if (flag == "--alpha") alpha = std::strtod(value.c_str(), &end);
    else if (flag == "--seed") seed = std::strtoul(value.c_str(), &end, 10);
    else return fail("unknown option '" + flag + "'");
    if (end && (*end != '\0' || value.empty())) return fail(flag + " expects a number, got '" + value + "'");
  }
  if (!(time_limit > 0) || !(alpha > 0)) return fail("--time and --alpha must be positive");
  scene s;
  try {
    s = scene_arg == "builtin" ? builtin_scene() : load_scene(scene_arg);
  } catch (const scene_error& e) {
    return fail(e.what());
  }
  std::error_code ec;
  fs::create_directories(out, ec);
  if (ec) return fail(out.string() + ": cannot create the output folder: " + ec.message());

  ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
  ompl::RNG::setSeed(static_cast<std::uint_fast32_t>(seed));
  auto space = std::make_shared<ob::SE3StateSpace>();
  ob::RealVectorBounds bounds(3);
  for (unsigned i = 0; i < 3; ++i) {
    bounds.setLow(i, s.bounds.min()[i]);
    bounds.setHigh(i, s.bounds.max()[i]);
  }
  space->setBounds(bounds);
  space->setSubspaceWeight(1, alpha);  // d = |dp| + alpha acos|q1.q2|, as cknn-plan

  const collision_checker checker{s, {1.0, alpha}};
  auto ctx = checker.make_context();  // RRT* checks from this thread only
  og::SimpleSetup ss(space);
  ss.setStateValidityChecker([&](const ob::State* st) { return checker.valid(ctx, to_pose(st)); });
  ss.getSpaceInformation()->setStateValidityCheckingResolution(0.01);  // OMPL's default, made explicit
  ob::ScopedState<ob::SE3StateSpace> start(space), goal(space);
  set_state(start, s.start);
  set_state(goal, s.goal);
  ss.setStartAndGoalStates(start, goal);
  ss.setOptimizationObjective(std::make_shared<ob::PathLengthOptimizationObjective>(ss.getSpaceInformation()));
  auto planner = std::make_shared<og::RRTstar>(ss.getSpaceInformation());  // range 0.2 extent, bias 0.05
  ss.setPlanner(planner);
  ss.setup();

  struct improvement {
    double time, cost;
  };
  std::vector<improvement> record;
  const auto t0 = std::chrono::steady_clock::now();
  ss.getProblemDefinition()->setIntermediateSolutionCallback(
      [&](const ob::Planner*, const std::vector<const ob::State*>&, const ob::Cost cost) {
        record.push_back({std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), cost.value()});
      });
  const ob::PlannerStatus status = ss.solve(time_limit);
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const bool solved = status == ob::PlannerStatus::EXACT_SOLUTION;

  std::ofstream csv(out / "convergence.csv");
  csv << "time,best_cost\n";
  for (const auto& r : record) csv << r.time << ',' << r.cost << '\n';
  std::ofstream js(out / "stats.json");
  js << "{\n  \"planner\": \"ompl::geometric::RRTstar\",\n  \"scene\": \"" << s.name << "\",\n  \"seed\": " << seed
     << ",\n  \"time_limit_s\": " << time_limit << ",\n  \"elapsed_s\": " << elapsed
     << ",\n  \"solved\": " << (solved ? "true" : "false") << ",\n  \"first_solution_s\": "
     << (record.empty() ? std::string("null") : std::to_string(record.front().time)) << ",\n  \"best_cost\": "
     << (record.empty() ? std::string("null") : std::to_string(record.back().cost)) << ",\n  \"iterations\": "
     << planner->numIterations() << "\n}\n";
  if (!csv || !js) return fail(out.string() + ": cannot write the outputs");
  std::cout << "cknn-plan-ompl: " << (solved ? "solved" : "no solution") << " in " << elapsed << " s"
            << (record.empty() ? "" : ", first solution at " + std::to_string(record.front().time) +
                                          " s, best cost " + std::to_string(record.back().cost))
            << "\n";
  return solved ? 0 : 1;
}
