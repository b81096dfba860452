// SPDX-License-Identifier: BSD-3-Clause
// PRRT*'s convergence per sample, pinned at one thread (where a seed fixes the run):
// - in an empty scene the best cost is near the straight-line cost (the optimum) and never rises;
// - on Easy and on the built-in office the cost after a fixed number of samples is no worse than a
//   recorded reference.
// All bounds are per sample, so machine load does not move them.
#include <gtest/gtest.h>

#include <algorithm>
#include <cknn/planner/prrt_star.hpp>
#include <cknn/planner/scene.hpp>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <vector>

using namespace cknn::planner;

namespace {

/// No obstacle within reach: a 100^3 box of free space (the checker needs an environment mesh, so
/// a 1-unit box lies far outside the bounds), a 4 x 2 x 1 box robot, start and goal at opposite
/// corners and a quarter turn apart about z.
scene empty_scene() {
  scene s;
  s.name = "empty";
  s.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(100, 100, 100));
  add_box(s.robot, {-2, -1, -0.5}, {2, 1, 0.5});
  add_box(s.environment, {1000, 1000, 1000}, {1001, 1001, 1001});
  s.start.position = {10, 10, 10};
  s.goal.position = {90, 90, 90};
  s.goal.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()));
  return s;
}

prrt_options one_thread(std::uint64_t samples, std::uint64_t seed) {
  prrt_options o;
  o.threads = 1;
  o.time_limit = 600;  // the sample budget ends the run
  o.max_samples = samples;
  o.seed = seed;
  o.certify_edges = false;
  return o;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
}

}  // namespace

// In free space the first goal samples steer straight from the tree towards the goal, so RRT*'s
// best cost starts close to the optimum c* (the straight line, |dp| + 100 angle = 217.1 here) and
// can only fall. The bound tested: over seeds 1-5, the median relative excess (c - c*) / c* after
// 1000 samples is below 6% (measured: 4.9%), no run is below c*, and no run's cost at 2000
// samples exceeds its cost at 1000 (one thread and a seed fix the run, so the 1000-sample run is
// the first half of the other).
TEST(prrt_star_convergence, empty_scene_is_near_the_straight_line_and_never_worsens) {
  const scene s = empty_scene();
  const metric_weights w = prrt_options{}.weights;
  const double optimum = distance(w, s.start, s.goal);
  std::vector<double> excess;
  for (std::uint64_t seed = 1; seed <= 5; ++seed) {
    double cost_at[2] = {0, 0};
    for (const std::uint64_t n : {1000, 2000}) {
      prrt_star planner{s, one_thread(n, seed)};
      const prrt_result r = planner.solve();
      ASSERT_TRUE(r.solved) << "seed " << seed << ", " << n << " samples";
      EXPECT_GE(r.best_cost, optimum * (1 - 1e-12)) << "seed " << seed << ": below the straight line";
      EXPECT_EQ(planner.check_tree(), "");
      cost_at[n == 2000] = r.best_cost;
    }
    EXPECT_LE(cost_at[1], cost_at[0]) << "seed " << seed;
    excess.push_back((cost_at[0] - optimum) / optimum);
  }
  EXPECT_LT(median(excess), 0.06) << "median excess over the straight line after 1000 samples";
}

// Easy (OMPL.app), 20000 samples, one thread, --no-certify: the per-sample comparison with OMPL's
// RRT* in docs/planner.md. Recorded: 242.3 (seed 1; seed 2 gives 353.5, left out to keep the test
// short); before the neighbourhood matched OMPL's these were 314.2 and 386.8. Tolerance 3% for floating-point differences between
// compilers and libraries. Skipped when the scene files are absent.
TEST(prrt_star_convergence, easy_cost_at_20000_samples_is_no_worse_than_recorded) {
  const std::filesystem::path cfg = std::filesystem::path(CKNN_OMPLAPP_DIR) / "Easy.cfg";
  if (!std::filesystem::exists(cfg)) GTEST_SKIP() << "no " << cfg.string();
  const scene s = load_scene(cfg);
  prrt_star planner{s, one_thread(20000, 1)};
  const prrt_result r = planner.solve();
  ASSERT_TRUE(r.solved);
  EXPECT_EQ(r.samples, 20000u);
  EXPECT_LE(r.best_cost, 242.3 * 1.03);
}

// The built-in office, 30000 samples (its first solution needs about 20000 at one thread), one
// thread, --no-certify. Recorded: 442.0 (seed 1) and 336.5 (seed 2); tolerance 3% as above.
TEST(prrt_star_convergence, builtin_office_cost_at_30000_samples_is_no_worse_than_recorded) {
  const scene s = builtin_scene();
  const double reference[] = {442.0, 336.5};
  for (std::uint64_t seed = 1; seed <= 2; ++seed) {
    prrt_star planner{s, one_thread(30000, seed)};
    const prrt_result r = planner.solve();
    ASSERT_TRUE(r.solved) << "seed " << seed;
    EXPECT_EQ(r.samples, 30000u);
    EXPECT_LE(r.best_cost, reference[seed - 1] * 1.03) << "seed " << seed;
  }
}
