// SPDX-License-Identifier: BSD-3-Clause
// cknn-plan-ompl: one of OMPL's own single-threaded optimal planners (--planner: RRT* by default,
// Informed RRT*, SORRT*, BIT*, ABIT*, AIT*; through SimpleSetup, their default structures) on the
// same scene, metric and collision checker as cknn-plan, for the comparisons in docs/planner.md
// and docs/reports/planner-measurements-2026-12-21.md (scripts/compare_ompl.sh).
//
//   cknn-plan-ompl --scene Home.cfg --time 60 --seed 3 --out out/ompl_home_3
//   cknn-plan-ompl --scene Easy.cfg --samples 20000 --time 600 --out out/ompl_easy   (equal
//   samples)
//
// Same problem as cknn-plan --no-certify: SE(3) with subspace weights (1, alpha), so OMPL's
// distance, path-length cost, maximum extent, 1% motion resolution, 0.2-extent range and 0.05 goal
// bias all equal cknn-plan's; states are checked by the same FCL checker (OMPL counts a motion's
// check points per component, so its motion checks are finer in rotation than cknn-plan's; see
// docs/reports/planner-measurements-2026-12-21.md). Writes DIR/convergence.csv (time, best cost and
// iterations at every improvement) and DIR/stats.json. Exit status: 0 solved, 1 not, 2 bad
// arguments or files.
//
// Two options take away the differences that remain, for a paired comparison:
// --cknn-samples draws cknn-plan's own sample sequence for the seed (the sample_stream of its
// single thread, goal samples included, so OMPL's goal bias is set to 0 and the goal is sampled
// throughout, as cknn-plan does), and --cknn-motion-checks checks motions with cknn-plan's checker
// (its step and order) instead of OMPL's DiscreteMotionValidator. With both, the two planners
// grow the same nodes from the same samples, and their costs differ only by how RRT* connects
// them.
#include <ompl/base/MotionValidator.h>
#include <ompl/base/PlannerData.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/StateSampler.h>
#include <ompl/base/objectives/PathLengthOptimizationObjective.h>
#include <ompl/base/spaces/SE3StateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/informedtrees/ABITstar.h>
#include <ompl/geometric/planners/informedtrees/AITstar.h>
#include <ompl/geometric/planners/informedtrees/BITstar.h>
#include <ompl/geometric/planners/rrt/InformedRRTstar.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/geometric/planners/rrt/SORRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cknn/planner/collision.hpp>
#include <cknn/planner/prrt_star.hpp>
#include <cknn/planner/scene.hpp>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "command_line.hpp"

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

void set_state(ob::SE3StateSpace::StateType* s, const pose& p) {
  s->setXYZ(p.position.x(), p.position.y(), p.position.z());
  s->rotation().x = p.orientation.x();
  s->rotation().y = p.orientation.y();
  s->rotation().z = p.orientation.z();
  s->rotation().w = p.orientation.w();
}

// Hands OMPL the samples of cknn-plan's stream, one per call, in order: the planner asks once per
// iteration, so iteration i gets cknn-plan's sample i. Every sampler allocated for the space
// reads the one stream.
class stream_sampler : public ob::StateSampler {
 public:
  stream_sampler(const ob::StateSpace* space, sample_stream& stream)
      : ob::StateSampler(space), stream_(stream) {}
  void sampleUniform(ob::State* state) override {
    set_state(state->as<ob::SE3StateSpace::StateType>(), stream_.next().state);
  }
  void sampleUniformNear(ob::State*, const ob::State*, double) override {
    throw std::logic_error(
        "cknn-plan-ompl --cknn-samples: only uniform samples come from cknn-plan's stream");
  }
  void sampleGaussian(ob::State*, const ob::State*, double) override {
    throw std::logic_error(
        "cknn-plan-ompl --cknn-samples: only uniform samples come from cknn-plan's stream");
  }

 private:
  sample_stream& stream_;
};

// cknn-plan's motion check (collision_checker::motion_valid: the end state, then the interior
// at its step, coarse to fine) in place of OMPL's DiscreteMotionValidator.
class checker_motion_validator : public ob::MotionValidator {
 public:
  checker_motion_validator(const ob::SpaceInformationPtr& si, const collision_checker& checker,
                           collision_checker::context& ctx)
      : ob::MotionValidator(si), checker_(checker), ctx_(ctx) {}
  bool checkMotion(const ob::State* s1, const ob::State* s2) const override {
    const bool ok = checker_.motion_valid(ctx_, to_pose(s1), to_pose(s2));
    ++(ok ? valid_ : invalid_);
    return ok;
  }
  bool checkMotion(const ob::State*, const ob::State*,
                   std::pair<ob::State*, double>&) const override {
    throw std::logic_error(
        "cknn-plan-ompl --cknn-motion-checks: RRT* asks only whether a motion is valid");
  }

 private:
  const collision_checker& checker_;
  collision_checker::context& ctx_;
};

int fail(const std::string& what) {
  std::cerr << "cknn-plan-ompl: " << what << "\n";
  return 2;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scene_arg = "builtin";
  double time_limit = 10, alpha = 100;
  std::uint32_t seed = 1;
  std::uint64_t samples = 0;
  fs::path out = "out/ompl";
  bool cknn_samples = false, cknn_motion_checks = false;
  std::string planner_name = "rrtstar";
  CLI::App app{
      "cknn-plan-ompl: OMPL's RRT* on cknn-plan's problem, metric and collision checker.\n"
      "Exit status: 0 solved, 1 no solution, 2 bad arguments or files.",
      "cknn-plan-ompl"};
  // A later occurrence of an option wins, so scripts/demo.sh's defaults yield to the caller's.
  app.option_defaults()->always_capture_default()->multi_option_policy(
      CLI::MultiOptionPolicy::TakeLast);
  app.add_option("--scene", scene_arg, "OMPL.app problem file (.cfg), or 'builtin'");
  app.add_option("--time", time_limit, "seconds of planning")->check(CLI::Range(1e-9, 1e9));
  app.add_option("--samples", samples,
                 "stop after this many iterations, or at --time (0: no limit)");
  app.add_option("--seed", seed, "OMPL's random seed");
  app.add_option("--alpha", alpha, "rotation weight of the SE(3) metric")
      ->check(CLI::Range(1e-9, 1e9));
  app.add_option("--out", out, "output folder");
  app.add_option("--planner", planner_name,
                 "OMPL planner, at its defaults (RRT*'s range and goal bias as cknn-plan's)")
      ->check(CLI::IsMember(
          {"rrtstar", "informed-rrtstar", "sorrtstar", "bitstar", "abitstar", "aitstar"}));
  app.add_flag(
      "--cknn-samples", cknn_samples,
      "draw cknn-plan's sample sequence for --seed (goal samples included, goal bias 0 in OMPL)");
  app.add_flag("--cknn-motion-checks", cknn_motion_checks,
               "check motions as cknn-plan does (its step and order) instead of OMPL's "
               "DiscreteMotionValidator");
  if (const int status = apps::parse_command_line(app, argc, argv, "cknn-plan-ompl"); status >= 0)
    return status;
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
  ompl::RNG::setSeed(seed);
  auto space = std::make_shared<ob::SE3StateSpace>();
  ob::RealVectorBounds bounds(3);
  for (unsigned i = 0; i < 3; ++i) {
    bounds.setLow(i, s.bounds.min()[i]);
    bounds.setHigh(i, s.bounds.max()[i]);
  }
  space->setBounds(bounds);
  space->setSubspaceWeight(1, alpha);                 // d = |dp| + alpha acos|q1.q2|, as cknn-plan
  const double goal_bias = prrt_options{}.goal_bias;  // 0.05, OMPL's default too
  sample_stream stream{s, goal_bias, seed, 0};        // cknn-plan's single thread's stream
  if (cknn_samples)
    space->setStateSamplerAllocator([&stream](const ob::StateSpace* sp) {
      return std::make_shared<stream_sampler>(sp, stream);
    });

  const collision_checker checker{s, {1.0, alpha}};
  auto ctx = checker.make_context();  // RRT* checks from this thread only
  og::SimpleSetup ss(space);
  ss.setStateValidityChecker([&](const ob::State* st) { return checker.valid(ctx, to_pose(st)); });
  ss.getSpaceInformation()->setStateValidityCheckingResolution(
      0.01);  // OMPL's default, made explicit
  if (cknn_motion_checks)
    ss.getSpaceInformation()->setMotionValidator(
        std::make_shared<checker_motion_validator>(ss.getSpaceInformation(), checker, ctx));
  ob::ScopedState<ob::SE3StateSpace> start(space), goal(space);
  set_state(start.get(), s.start);
  set_state(goal.get(), s.goal);
  ss.setStartAndGoalStates(start, goal);
  ss.setOptimizationObjective(
      std::make_shared<ob::PathLengthOptimizationObjective>(ss.getSpaceInformation()));
  const ob::SpaceInformationPtr& si = ss.getSpaceInformation();
  ob::PlannerPtr planner;
  if (planner_name == "rrtstar" || planner_name == "informed-rrtstar" ||
      planner_name == "sorrtstar") {
    std::shared_ptr<og::RRTstar> rrt;
    if (planner_name == "rrtstar") rrt = std::make_shared<og::RRTstar>(si);
    if (planner_name == "informed-rrtstar") rrt = std::make_shared<og::InformedRRTstar>(si);
    if (planner_name == "sorrtstar") rrt = std::make_shared<og::SORRTstar>(si);
    // Range 0.2 extent by default, as cknn-plan's; with --cknn-samples the stream draws the goal.
    rrt->setGoalBias(cknn_samples ? 0.0 : goal_bias);
    planner = rrt;
  } else if (cknn_samples) {
    return fail("--cknn-samples feeds the RRT* family only (" + planner_name +
                " draws batches of samples)");
  } else if (planner_name == "bitstar") {
    planner = std::make_shared<og::BITstar>(si);
  } else if (planner_name == "abitstar") {
    planner = std::make_shared<og::ABITstar>(si);
  } else {
    planner = std::make_shared<og::AITstar>(si);
  }
  ss.setPlanner(planner);
  ss.setup();
  // Iterations as each planner counts them (RRT*: samples; BIT*, ABIT*, AIT*: edge expansions).
  const auto iterations = [&planner]() -> unsigned long long {
    const auto& progress = planner->getPlannerProgressProperties();
    const auto it = progress.find("iterations INTEGER");
    return it == progress.end() ? 0 : std::stoull(it->second());
  };
  const auto rrt = std::dynamic_pointer_cast<og::RRTstar>(planner);

  struct improvement {
    double time, cost;
    unsigned long long samples;
  };
  std::vector<improvement> record;
  const auto t0 = std::chrono::steady_clock::now();
  ss.getProblemDefinition()->setIntermediateSolutionCallback(
      [&](const ob::Planner*, const std::vector<const ob::State*>&, const ob::Cost cost) {
        record.push_back(
            {std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(),
             cost.value(), iterations()});
      });
  // AIT* reports no intermediate solutions: the termination condition, which every planner
  // evaluates on its own thread between steps, also records a cheaper exact solution it finds in
  // the problem definition (read at most every 10 ms).
  double last_poll = 0;
  const auto poll = [&] {
    const double now = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (now < last_poll + 0.01) return;
    last_poll = now;
    for (const ob::PlannerSolution& sol : ss.getProblemDefinition()->getSolutions())
      if (!sol.approximate_ && (record.empty() || sol.cost_.value() < record.back().cost))
        record.push_back({now, sol.cost_.value(), iterations()});
  };
  const ob::PlannerStatus status = ss.solve(ob::PlannerTerminationCondition([&] {
    poll();
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >=
               time_limit ||
           (samples && iterations() >= samples);
  }));
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const bool solved = status == ob::PlannerStatus::EXACT_SOLUTION;

  ob::PlannerData data(ss.getSpaceInformation());
  planner->getPlannerData(data);
  std::ofstream csv(out / "convergence.csv");
  csv << "time,best_cost,samples\n"
      << std::setprecision(10);  // as cknn-plan's, for paired comparisons
  for (const auto& r : record) csv << r.time << ',' << r.cost << ',' << r.samples << '\n';
  nlohmann::json stats = {
      {"planner", planner->getName()},
      {"scene", s.name},
      {"seed", seed},
      {"time_limit_s", time_limit},
      {"max_samples", samples},
      {"elapsed_s", elapsed},
      {"solved", solved},
      {"first_solution_s",
       record.empty() ? nlohmann::json(nullptr) : nlohmann::json(record.front().time)},
      {"first_solution_samples",
       record.empty() ? nlohmann::json(nullptr) : nlohmann::json(record.front().samples)},
      {"best_cost", record.empty() ? nlohmann::json(nullptr) : nlohmann::json(record.back().cost)},
      {"samples", iterations()},
      {"tree_nodes", data.numVertices()},
      {"range", rrt ? nlohmann::json(rrt->getRange()) : nlohmann::json(nullptr)},
      {"cknn_samples", cknn_samples},
      {"cknn_motion_checks", cknn_motion_checks},
      {"extent", space->getMaximumExtent()}};
  std::ofstream js(out / "stats.json");
  js << stats.dump(2) << "\n";
  if (!csv || !js) return fail(out.string() + ": cannot write the outputs");
  std::cout << "cknn-plan-ompl: " << (solved ? "solved" : "no solution") << " in " << elapsed
            << " s"
            << (record.empty() ? ""
                               : ", first solution at " + std::to_string(record.front().time) +
                                     " s, best cost " + std::to_string(record.back().cost))
            << "\n";
  return solved ? 0 : 1;
}
