// SPDX-License-Identifier: BSD-3-Clause
// cknn-ompl-example -- OMPL's RRT* on SE(3), once with cknn's adapter and once with OMPL's default
// nearest-neighbour structure (GNAT), from the same seed and for the same number of iterations.
//
// The robot is a thin rod of length 1 that must pass through a 0.8 x 0.8 window in a wall, so it
// has to turn; a few more boxes clutter the way. Validity is an exact segment-versus-box test.
// Both runs must find a solution (exit status 1 otherwise). Both draw the same random numbers (see
// plan_in_child and seeded), and both searches are exact, so they normally grow the same tree: the
// program says whether the final cost and the number of states agree.
//
//   cknn-ompl-example [--iterations N] [--seed S] [--repeats R]   (defaults: 5000, 42, 1)
// With R > 1 both runs are repeated R times, in alternating order, and iterations per second are
// summarised as min / median / max, by wall-clock and by CPU time.
#include <cknn/ompl.hpp>

#include <ompl/base/PlannerTerminationCondition.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/SE3StateSpace.h>
#include <ompl/base/terminationconditions/IterationTerminationCondition.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>
#include <sys/wait.h>
#include <unistd.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <memory>
#include <numbers>
#include <string>
#include <vector>

namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

struct box {
  Eigen::Vector3d lo, hi;
};

// A wall at x in [-0.25, 0.25] with a window |y| < 0.4, |z| < 0.4, and three obstacles beyond it.
const std::array<box, 7> scene{{
    {{-0.25, -4.0, -2.0}, {0.25, -0.6, 2.0}},  // wall, left of the window
    {{-0.25, 0.6, -2.0}, {0.25, 4.0, 2.0}},    // wall, right of the window
    {{-0.25, -0.6, -2.0}, {0.25, 0.6, -0.6}},  // wall, below the window
    {{-0.25, -0.6, 0.6}, {0.25, 0.6, 2.0}},    // wall, above the window
    {{1.2, -1.0, -0.6}, {1.6, 1.0, 0.6}},      // a block right behind the window
    {{-2.0, -3.0, -2.0}, {-1.5, -0.5, 1.0}},   // clutter on the start side
    {{2.0, 0.5, -1.0}, {2.5, 3.0, 2.0}},       // clutter on the goal side
}};
constexpr double rod_length = 1.5;

/// Whether the segment p + t d, t in [0, 1], meets box b: clip the parameter interval by the
/// three slabs of the box and see whether anything is left.
bool segment_hits(const Eigen::Vector3d& p, const Eigen::Vector3d& d, const box& b) {
  double t_in = 0.0, t_out = 1.0;
  for (int i = 0; i < 3; ++i) {
    if (std::abs(d[i]) < 1e-12) {
      if (p[i] < b.lo[i] || p[i] > b.hi[i]) return false;  // parallel to the slab and outside it
      continue;
    }
    double t0 = (b.lo[i] - p[i]) / d[i], t1 = (b.hi[i] - p[i]) / d[i];
    if (t0 > t1) std::swap(t0, t1);
    t_in = std::max(t_in, t0);
    t_out = std::min(t_out, t1);
    if (t_in > t_out) return false;
  }
  return true;
}

bool rod_is_free(const ob::State* s) {
  const auto* state = s->as<ob::SE3StateSpace::StateType>();
  const auto& r = state->rotation();
  const Eigen::Quaterniond q{r.w, r.x, r.y, r.z};  // Eigen takes (w, x, y, z)
  const Eigen::Vector3d axis = q.normalized() * Eigen::Vector3d::UnitX();
  const Eigen::Vector3d centre{state->getX(), state->getY(), state->getZ()};
  const Eigen::Vector3d from = centre - 0.5 * rod_length * axis;
  for (const box& b : scene)
    if (segment_hits(from, rod_length * axis, b)) return false;
  return true;
}

/// A state sampler whose generator starts from a given seed. OMPL seeds every generator from one
/// process-wide sequence, and GNAT takes a seed from it that cknn does not; the samplers of both
/// runs would otherwise start from different seeds.
template <class Sampler>
struct seeded : Sampler {
  seeded(const ob::StateSpace* space, std::uint32_t seed) : Sampler(space) {
    this->rng_.setLocalSeed(seed);
  }
};

struct run_result {
  bool solved = false;
  unsigned iterations = 0;
  unsigned states = 0;
  double seconds = 0;      // wall-clock time of solve()
  double cpu_seconds = 0;  // the process's CPU time in solve(): less disturbed on a busy machine
  double cost = 0;
};

/// One RRT* run. With_cknn picks the nearest-neighbour structure; everything else is the same.
run_result plan(bool with_cknn, unsigned iterations, std::uint32_t seed) {
  auto space = std::make_shared<ob::SE3StateSpace>();
  space->getSubspace(0)->setStateSamplerAllocator(
      [seed](const ob::StateSpace* s) -> ob::StateSamplerPtr {
        return std::make_shared<seeded<ob::RealVectorStateSampler>>(s, seed);
      });
  space->getSubspace(1)->setStateSamplerAllocator(
      [seed](const ob::StateSpace* s) -> ob::StateSamplerPtr {
        return std::make_shared<seeded<ob::SO3StateSampler>>(s, seed + 1);
      });
  ob::RealVectorBounds bounds(3);
  bounds.setLow(0, -4), bounds.setHigh(0, 4);
  bounds.setLow(1, -4), bounds.setHigh(1, 4);
  bounds.setLow(2, -2), bounds.setHigh(2, 2);
  space->setBounds(bounds);
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(rod_is_free);
  si->setStateValidityCheckingResolution(0.005);
  si->setup();

  ob::ScopedState<ob::SE3StateSpace> start(space), goal(space);
  start->setXYZ(-3, 0, 0);
  start->rotation().setAxisAngle(0, 0, 1, std::numbers::pi / 2);  // rod along y: across the window
  goal->setXYZ(3, 0, 0);
  goal->rotation().setAxisAngle(0, 0, 1, std::numbers::pi / 2);
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  pdef->setStartAndGoalStates(start, goal, 0.5);

  auto planner = std::make_shared<og::RRTstar>(si);
  if (with_cknn) planner->setNearestNeighbors<cknn::ompl::se3_nearest_neighbors>();
  planner->setProblemDefinition(pdef);

  ob::IterationTerminationCondition budget(iterations);
  const std::clock_t c0 = std::clock();
  const auto t0 = std::chrono::steady_clock::now();
  const ob::PlannerStatus status = planner->solve(budget);
  const auto t1 = std::chrono::steady_clock::now();
  const std::clock_t c1 = std::clock();

  run_result r;
  r.solved = status == ob::PlannerStatus::EXACT_SOLUTION;
  r.iterations = planner->numIterations();
  r.seconds = std::chrono::duration<double>(t1 - t0).count();
  r.cpu_seconds = static_cast<double>(c1 - c0) / CLOCKS_PER_SEC;
  r.cost = planner->bestCost().value();
  ob::PlannerData data(si);
  planner->getPlannerData(data);
  r.states = data.numVertices();
  return r;
}

/// Runs plan() in a child process that seeds OMPL first, so that the generators OMPL creates before
/// GNAT (the planner's own, for its goal bias) start from the same seeds in both runs:
/// ompl::RNG::setSeed takes effect only before a process's first generator.
bool plan_in_child(bool with_cknn, unsigned iterations, unsigned seed, run_result& out) {
  int fd[2];
  if (pipe(fd) != 0) return false;
  const pid_t pid = fork();
  if (pid < 0) return false;
  if (pid == 0) {
    close(fd[0]);
    ompl::RNG::setSeed(seed);
    const run_result r = plan(with_cknn, iterations, seed);
    const bool sent = write(fd[1], &r, sizeof r) == static_cast<ssize_t>(sizeof r);
    _exit(sent ? 0 : 1);
  }
  close(fd[1]);
  const bool received = read(fd[0], &out, sizeof out) == static_cast<ssize_t>(sizeof out);
  close(fd[0]);
  int status = 0;
  waitpid(pid, &status, 0);
  return received && WIFEXITED(status) && WEXITSTATUS(status) == 0;
}

/// "min / median / max" of values.
std::string spread(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  char text[96];
  std::snprintf(text, sizeof text, "%.0f / %.0f / %.0f", v.front(), v[v.size() / 2], v.back());
  return text;
}

}  // namespace

int main(int argc, char** argv) {
  unsigned iterations = 5000, seed = 42, repeats = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    const unsigned long v = std::strtoul(argv[i + 1], nullptr, 10);
    if (std::strcmp(argv[i], "--iterations") == 0)
      iterations = static_cast<unsigned>(v);
    else if (std::strcmp(argv[i], "--seed") == 0)
      seed = static_cast<unsigned>(v);
    else if (std::strcmp(argv[i], "--repeats") == 0)
      repeats = std::max(1u, static_cast<unsigned>(v));
    else {
      std::fprintf(stderr, "usage: %s [--iterations N] [--seed S] [--repeats R]\n", argv[0]);
      return 2;
    }
  }
  ompl::msg::setLogLevel(ompl::msg::LOG_WARN);
  std::printf("RRT* on SE(3), rod through a window: %u iterations, seed %u, %u repeat(s)\n",
              iterations, seed, repeats);

  const char* names[2] = {"cknn::ompl::se3_nearest_neighbors", "OMPL default (GNAT)"};
  std::vector<double> wall_rate[2], cpu_rate[2];
  bool ok = true, same_trees = true;
  for (unsigned rep = 0; rep < repeats; ++rep) {
    run_result results[2];
    for (int j = 0; j < 2; ++j) {
      const int k = (j + static_cast<int>(rep)) % 2;  // alternate which goes first
      if (!plan_in_child(k == 0, iterations, seed, results[k])) {
        std::printf("%-34s  the run failed\n", names[k]);
        return 1;
      }
      const run_result& r = results[k];
      std::printf(
          "%-34s  %s  %u iterations, %u states, cost %.4f; %.3f s wall = %.0f it/s, %.3f s CPU = "
          "%.0f it/s\n",
          names[k], r.solved ? "solved  " : "UNSOLVED", r.iterations, r.states, r.cost, r.seconds,
          r.iterations / r.seconds, r.cpu_seconds, r.iterations / r.cpu_seconds);
      wall_rate[k].push_back(r.iterations / r.seconds);
      cpu_rate[k].push_back(r.iterations / r.cpu_seconds);
      ok = ok && r.solved;
    }
    same_trees =
        same_trees && results[0].states == results[1].states && results[0].cost == results[1].cost;
  }
  std::printf("iterations/s, min / median / max over %u repeat(s):\n", repeats);
  for (int k = 0; k < 2; ++k)
    std::printf("%-34s  wall %s  CPU %s\n", names[k], spread(wall_rate[k]).c_str(),
                spread(cpu_rate[k]).c_str());
  std::printf("same tree (states and cost) in every repeat: %s\n", same_trees ? "yes" : "no");
  return ok ? 0 : 1;
}
