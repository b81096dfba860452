// SPDX-License-Identifier: BSD-3-Clause
// PRRT*'s convergence per sample, pinned at one thread (where a seed fixes the run):
// - in an empty scene the tree's excess over the straight-line costs falls at RRT*'s rate, and
//   the best cost never rises;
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
  s.goal.orientation =
      Eigen::Quaterniond(Eigen::AngleAxisd(std::numbers::pi / 2, Eigen::Vector3d::UnitZ()));
  return s;
}

prrt_options one_thread(std::uint64_t samples, std::uint64_t seed) {
  prrt_options o;
  o.threads = 1;
  o.time_limit = 600;  // the sample budget ends the run
  o.max_samples = samples;
  o.seed = seed;
  o.certify = certify_mode::none;
  return o;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2] : (v[v.size() / 2 - 1] + v[v.size() / 2]) / 2;
}

/// The tree's excess in free space, where the optimal cost-to-come of a node v is the straight
/// line d(start, v): the median over the nodes of (cost(v) - d(start, v)) / d(start, v).
double median_excess(const prrt_star& planner, const scene& s, const metric_weights& w) {
  std::vector<double> excess;
  for (const node* v : planner.nodes()) {
    const double d = distance(w, s.start, v->state);
    if (d > 0) excess.push_back((v->cost() - d) / d);
  }
  return median(excess);
}

}  // namespace

// RRT*'s rate in free space. The expected excess of a cost-to-come over the optimum falls like
// (ln n / n)^(1/d) with n samples (d = 6 for SE(3)), so from n = 1000 to n = 4000 the tree's
// median excess (median_excess) must shrink at least by the factor
// ((ln 4000 / 4000) / (ln 1000 / 1000))^(1/6) = 0.818. Tested per seed (1-3); measured 0.66-0.70.
// The neighbourhood decides it: with only the k_rrg ln n nearest (about 25-30 here) the excess
// grows instead (0.058 -> 0.066, ratio 1.14). The rotation weight is 1 so that a few thousand
// samples already fill the space densely enough for the rate to show (with weight 100 the
// excess stays at 0.14-0.16 up to 8000 samples, and so does the goal's cost). Besides: no goal
// cost is below the straight line, none rises from 1000 to 4000 samples (one thread and a seed
// fix the run, so the shorter run is the start of the longer), and the trees are exact.
TEST(prrt_star_convergence, empty_scene_excess_falls_at_the_rrt_star_rate) {
  const scene s = empty_scene();
  const std::uint64_t n1 = 1000, n2 = 4000;
  const double bound =
      std::pow((std::log(double(n2)) / double(n2)) / (std::log(double(n1)) / double(n1)), 1.0 / 6);
  for (std::uint64_t seed = 1; seed <= 3; ++seed) {
    double excess[2] = {0, 0}, goal[2] = {0, 0};
    for (const int i : {0, 1}) {
      prrt_options o = one_thread(i ? n2 : n1, seed);
      o.weights.rotation = 1;
      prrt_star planner{s, o};
      const prrt_result r = planner.solve();
      ASSERT_TRUE(r.solved) << "seed " << seed;
      EXPECT_EQ(planner.check_tree(), "");
      const double optimum = distance(o.weights, s.start, s.goal);
      EXPECT_GE(r.best_cost, optimum * (1 - 1e-12))
          << "seed " << seed << ": below the straight line";
      excess[i] = median_excess(planner, s, o.weights);
      goal[i] = r.best_cost;
    }
    EXPECT_LE(goal[1], goal[0]) << "seed " << seed;
    EXPECT_GT(excess[0], 0) << "seed " << seed;
    EXPECT_LE(excess[1], bound * excess[0])
        << "seed " << seed << ": median excess " << excess[0] << " at " << n1 << " samples, "
        << excess[1] << " at " << n2;
  }
}

// Easy (OMPL.app), 20000 samples, one thread, --no-certify: the per-sample comparison with OMPL's
// RRT* in docs/reports/planner-measurements-2026-12-21.md. Recorded: 242.3 (seed 1; seed 2 gives
// 353.5, left out to keep the test short); before the neighbourhood matched OMPL's these were 314.2
// and 386.8. Tolerance 3% for floating-point differences between compilers and libraries. Skipped
// when the scene files are absent.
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

// The built-in office, 45000 samples (its first solution needs 20000-40000 at one thread), one
// thread, --no-certify. Recorded: 365.36 (seed 4) and 435.67 (seed 5). With only the k_rrg ln n
// nearest as neighbours the same runs give 372.68 and 446.26 (2.0% and 2.4% more): the office's
// nodes are sparse for the range, so the two neighbourhoods agree on most samples (both are the
// k_rrg ln n nearest when fewer than that lie within the range), and seeds 1-3 give equal costs
// up to 30000 samples. Hence the tolerance is 1%, not 3%: the run is fixed for a build, and 1%
// absorbs floating-point differences between compilers and libraries but not the old
// neighbourhood.
TEST(prrt_star_convergence, builtin_office_cost_at_45000_samples_is_no_worse_than_recorded) {
  const scene s = builtin_scene();
  const std::uint64_t seeds[] = {4, 5};
  const double reference[] = {365.36, 435.67};
  for (int i = 0; i < 2; ++i) {
    prrt_star planner{s, one_thread(45000, seeds[i])};
    const prrt_result r = planner.solve();
    ASSERT_TRUE(r.solved) << "seed " << seeds[i];
    EXPECT_EQ(r.samples, 45000u);
    EXPECT_LE(r.best_cost, reference[i] * 1.01) << "seed " << seeds[i];
  }
}
