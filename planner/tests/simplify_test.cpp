// SPDX-License-Identifier: BSD-3-Clause
// Path simplification: the result joins the same start and goal, is shorter, and every motion of it
// passes the planner's checks (sampled at the planning step; certified, and so valid at a quarter
// of the step, when certification is on).
#include <gtest/gtest.h>

#include <cknn/planner/prrt_star.hpp>
#include <cknn/planner/scene.hpp>
#include <cknn/planner/simplify.hpp>

using namespace cknn::planner;

namespace {

void expect_valid(const collision_checker& checker, const std::vector<pose>& path, bool certified) {
  auto ctx = checker.make_context();
  for (std::size_t i = 1; i < path.size(); ++i) {
    // Certified motions re-verify at any step; sampled-only ones at the planning step.
    const double step = certified ? checker.resolution() / 4 : checker.resolution();
    EXPECT_TRUE(checker.motion_valid(ctx, path[i - 1], path[i], step)) << "segment " << i;
    if (certified) {
      EXPECT_GT(checker.certified_floor(ctx, path[i - 1], path[i]), 0.0) << "segment " << i;
    }
  }
}

}  // namespace

TEST(simplify, shortens_a_path_round_a_wall_and_keeps_every_motion_valid) {
  // A 100^3 room split by a wall at x in [45, 55] that leaves a gap at y > 70; a 4 x 2 x 1 box
  // robot.
  scene s;
  s.name = "wall";
  s.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(100, 100, 100));
  add_box(s.robot, {-2, -1, -0.5}, {2, 1, 0.5});
  add_box(s.environment, {45, -10, -10}, {55, 70, 110});
  s.start.position = {10, 30, 50};
  s.goal.position = {90, 30, 50};
  for (const bool certify : {false, true}) {
    prrt_options o;
    o.threads = 1;
    o.time_limit = 60;
    o.max_samples = 3000;
    o.seed = 2;
    o.certify = certify ? certify_mode::edges : certify_mode::none;
    prrt_star planner{s, o};
    const prrt_result r = planner.solve();
    ASSERT_TRUE(r.solved);
    simplify_options so;
    so.certify = certify;
    so.max_segment = planner.range();
    const std::vector<pose> shorter = simplify_path(planner.checker(), r.path, so);
    const metric_weights& w = planner.checker().weights();
    ASSERT_GE(shorter.size(), 2u);
    EXPECT_EQ(distance(w, shorter.front(), r.path.front()), 0.0);
    EXPECT_EQ(distance(w, shorter.back(), r.path.back()), 0.0);
    EXPECT_NEAR(path_cost(w, r.path), r.best_cost, 1e-6 * r.best_cost);
    EXPECT_LT(path_cost(w, shorter), r.best_cost) << "certify " << certify;
    expect_valid(planner.checker(), shorter, certify);
    // Deterministic for a seed.
    const std::vector<pose> again = simplify_path(planner.checker(), r.path, so);
    ASSERT_EQ(again.size(), shorter.size());
    EXPECT_EQ(path_cost(w, again), path_cost(w, shorter));
  }
}

TEST(simplify, leaves_a_single_motion_alone) {
  const scene s = builtin_scene();
  const collision_checker checker{s, {1.0, 100.0}};
  const std::vector<pose> two{s.start, s.start};
  EXPECT_EQ(simplify_path(checker, two).size(), 2u);
}
