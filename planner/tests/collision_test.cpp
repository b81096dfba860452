// SPDX-License-Identifier: BSD-3-Clause
// FCL collision checking: the metric and interpolation, motions in the built-in office, per-thread
// contexts, and the valid fractions measured in ../shared/scenarios/omplapp/README.md.
#include <gtest/gtest.h>

#include <cknn/cknn.hpp>
#include <cknn/planner/collision.hpp>
#include <cknn/planner/scene.hpp>
#include <filesystem>
#include <random>
#include <thread>
#include <utility>
#include <vector>

namespace fs = std::filesystem;
using namespace cknn::planner;

namespace {

pose at(double x, double y, double z) {
  pose p;
  p.position = {x, y, z};
  return p;
}

std::vector<pose> random_poses(const Eigen::AlignedBox3d& box, std::size_t n, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  std::vector<pose> out;
  for (std::size_t i = 0; i < n; ++i) {
    pose p;
    p.position = box.min() + Eigen::Vector3d(u(rng), u(rng), u(rng)).cwiseProduct(box.sizes());
    p.orientation = Eigen::Quaterniond::UnitRandom();  // uses std::rand: fine for a test
    out.push_back(p);
  }
  return out;
}

/// Motions between consecutive random poses of the box, cut to `fraction` of their length
/// (short motions: some free, some blocked).
std::vector<std::pair<pose, pose>> short_motions(const Eigen::AlignedBox3d& box, std::size_t n,
                                                 std::uint64_t seed, double fraction) {
  std::srand(static_cast<unsigned>(seed));
  const auto poses = random_poses(box, n, seed);
  std::vector<std::pair<pose, pose>> out;
  for (std::size_t i = 1; i < poses.size(); ++i) {
    pose a = poses[i - 1], b = poses[i];
    b.position = a.position + (b.position - a.position) * fraction;
    b.orientation = a.orientation.slerp(fraction, b.orientation);
    out.emplace_back(a, b);
  }
  return out;
}

/// A 0.5-thick wall at x = 0 with a 0.2 cube for a robot; bounds +-50 (1e-3 of the diagonal:
/// 0.173). Start and goal by default far from the wall, so that they leave that floor as it is.
scene thin_wall(const pose& start = at(-10, 0, 0), const pose& goal = at(-10, 20, 0)) {
  scene s;
  s.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(-50, -50, -50), Eigen::Vector3d(50, 50, 50));
  add_box(s.environment, {-0.25, -40, -40}, {0.25, 40, 40});
  add_box(s.robot, {-0.1, -0.1, -0.1}, {0.1, 0.1, 0.1});
  s.start = start;
  s.goal = goal;
  return s;
}

double valid_fraction(const scene& s, std::size_t n) {
  const collision_checker checker{s, {1.0, 100.0}};
  auto ctx = checker.make_context();
  std::srand(7);
  std::size_t valid = 0;
  for (const pose& p : random_poses(s.bounds, n, 11)) valid += checker.valid(ctx, p) ? 1 : 0;
  return double(valid) / double(n);
}

}  // namespace

TEST(metric, matches_cknn_se3_and_interpolation_is_linear_in_it) {
  const metric_weights w{1.0, 100.0};
  const cknn::se3<> space{1.0, 100.0};
  std::srand(3);
  const auto poses = random_poses(
      Eigen::AlignedBox3d(Eigen::Vector3d::Zero(), Eigen::Vector3d::Ones() * 10), 50, 5);
  for (std::size_t i = 1; i < poses.size(); ++i) {
    const pose& a = poses[i - 1];
    const pose& b = poses[i];
    const double d = distance(w, a, b);
    EXPECT_NEAR(d, space.distance({a.position, a.orientation}, {b.position, b.orientation}),
                1e-9 * (1 + d));
    EXPECT_NEAR(distance(w, a, interpolate(a, b, 0.0)), 0.0, 1e-6);
    EXPECT_NEAR(distance(w, b, interpolate(a, b, 1.0)), 0.0, 1e-6);
    EXPECT_NEAR(distance(w, a, interpolate(a, b, 0.3)), 0.3 * d, 1e-6 * (1 + d));
  }
}

TEST(collision_checker, default_resolution_is_one_percent_of_the_extent) {
  const scene s = builtin_scene();
  const collision_checker checker{s, {1.0, 100.0}};
  EXPECT_NEAR(checker.extent(), s.bounds.diagonal().norm() + 100.0 * M_PI / 2, 1e-12);
  EXPECT_NEAR(checker.resolution(), 0.01 * checker.extent(), 1e-12);
  EXPECT_THROW((collision_checker{s, {1.0, 100.0}, 0.0}), std::invalid_argument);
}

TEST(collision_checker, out_of_bounds_states_are_invalid) {
  const scene s = builtin_scene();
  const collision_checker checker{s, {1.0, 100.0}};
  auto ctx = checker.make_context();
  EXPECT_FALSE(checker.valid(ctx, at(-1, 20, 6)));
  EXPECT_FALSE(checker.valid(ctx, at(20, 20, 21)));
}

TEST(collision_checker, motions_through_walls_fail_and_through_free_space_pass) {
  const scene s = builtin_scene();
  const collision_checker checker{s, {1.0, 100.0}};
  auto ctx = checker.make_context();
  EXPECT_TRUE(checker.motion_valid(ctx, at(12, 8, 6), at(30, 30, 6)));  // inside room 1
  EXPECT_FALSE(
      checker.motion_valid(ctx, at(30, 8, 6), at(50, 8, 6)));  // through the wall at x = 40
  pose before = at(30, 20, 6), after = at(50, 20, 6);          // through the doorway, leg turned up
  before.orientation = after.orientation =
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()));
  EXPECT_TRUE(checker.motion_valid(ctx, before, after));
  EXPECT_FALSE(checker.motion_valid(ctx, at(30, 20, 6), at(50, 20, 6)));  // leg flat: 11 > 10 wide
  EXPECT_GT(ctx.state_checks(), 4u);
}

TEST(collision_checker, a_coarse_step_can_miss_a_thin_wall_that_a_fine_step_sees) {
  // A 0.5-thick wall between two free states: steps of 20 jump over it, steps of 0.25 do not.
  const collision_checker checker{thin_wall(), {1.0, 100.0}};
  auto ctx = checker.make_context();
  EXPECT_TRUE(
      checker.motion_valid(ctx, at(-10, 0, 0), at(10, 0, 0), 20.0 / 3));  // samples at +-3.3
  EXPECT_FALSE(checker.motion_valid(ctx, at(-10, 0, 0), at(10, 0, 0), 0.25));
}

TEST(collision_checker, threads_with_their_own_contexts_agree_with_one_thread) {
  const scene s = builtin_scene();
  const collision_checker checker{s, {1.0, 100.0}};
  std::srand(9);
  const auto poses = random_poses(s.bounds, 2000, 13);
  std::vector<char> expected(poses.size());
  {
    auto ctx = checker.make_context();
    for (std::size_t i = 0; i < poses.size(); ++i) expected[i] = checker.valid(ctx, poses[i]);
  }
  std::vector<std::vector<char>> got(4, std::vector<char>(poses.size()));
  {
    std::vector<std::jthread> threads;
    for (std::size_t t = 0; t < got.size(); ++t)
      threads.emplace_back([&, t] {
        auto ctx = checker.make_context();
        for (std::size_t i = 0; i < poses.size(); ++i) got[t][i] = checker.valid(ctx, poses[i]);
      });
  }
  for (const auto& g : got) EXPECT_EQ(g, expected);
}

TEST(collision_checker, valid_fractions_match_the_measured_facts) {
  const fs::path dir = CKNN_OMPLAPP_DIR;
  if (!fs::exists(dir / "Home.cfg")) GTEST_SKIP() << "no " << dir.string();
  // README: 0.17 (Home) and 0.43 (Cubicles) of uniform SE(3) samples are valid.
  EXPECT_NEAR(valid_fraction(load_scene(dir / "Home.cfg"), 4000), 0.17, 0.03);
  EXPECT_NEAR(valid_fraction(load_scene(dir / "cubicles.cfg"), 4000), 0.43, 0.03);
}

TEST(collision_checker, certification_sees_the_thin_wall_the_coarse_step_misses) {
  const collision_checker checker{thin_wall(), {1.0, 100.0}};
  auto ctx = checker.make_context();
  EXPECT_FALSE(checker.motion_certified(ctx, at(-10, 0, 0), at(10, 0, 0)));
  EXPECT_TRUE(checker.motion_certified(ctx, at(-10, 0, 0), at(-10, 30, 20)));  // beside the wall
}

TEST(collision_checker, the_lowered_floor_certifies_a_near_miss_and_never_a_contact) {
  // Past the wall's edge (y = 40) 0.05 away, below the fixed floor (0.173): motion_certified
  // rejects it, certified_floor certifies it at a floor of at most 0.05; through the wall, none.
  const collision_checker checker{thin_wall(), {1.0, 100.0}};
  auto ctx = checker.make_context();
  const pose a = at(-10, 40.15, 0), b = at(10, 40.15, 0);
  ASSERT_TRUE(checker.motion_valid(ctx, a, b, checker.resolution() / 16));
  EXPECT_FALSE(checker.motion_certified(ctx, a, b));
  const double floor = checker.certified_floor(ctx, a, b);
  EXPECT_GT(floor, 0.0);
  EXPECT_LE(floor, 0.05);
  EXPECT_EQ(checker.certified_floor(ctx, at(-10, 0, 0), at(10, 0, 0)), 0.0);
  EXPECT_EQ(checker.certified_floor(ctx, at(-10, 39.9, 0), at(10, 39.9, 0)), 0.0);  // clips it
  EXPECT_DOUBLE_EQ(checker.certified_floor(ctx, at(-10, 0, 0), at(-10, 30, 20)),
                   checker.min_clearance());  // far from the wall: the fixed floor suffices
}

TEST(collision_checker, certified_motions_pass_the_sampled_check_at_any_finer_step) {
  const scene s = builtin_scene();
  const collision_checker checker{s, {1.0, 100.0}};
  auto ctx = checker.make_context();
  std::size_t certified = 0, i = 0;
  for (const auto& [a, b] : short_motions(s.bounds, 1500, 21, 0.2)) {
    ++i;
    if (!checker.valid(ctx, a) || !checker.motion_certified(ctx, a, b)) continue;
    ++certified;
    EXPECT_TRUE(checker.motion_valid(ctx, a, b, checker.resolution() / 16)) << "motion " << i;
  }
  EXPECT_GT(certified, 20u);
}

TEST(collision_checker, a_start_closer_than_the_clearance_floor_can_still_be_left) {
  // The start's robot is 0.05 from the wall, below 1e-3 of the diagonal: the floor comes down to
  // half the start's clearance, so a motion away from the wall certifies; one through it never.
  const collision_checker far{thin_wall(), {1.0, 100.0}};
  EXPECT_DOUBLE_EQ(far.min_clearance(), 1e-3 * std::sqrt(3.0) * 100);
  const collision_checker checker{thin_wall(at(-0.4, 0, 0), at(-10, 20, 0)), {1.0, 100.0}};
  auto ctx = checker.make_context();
  const double c = checker.clearance(ctx, at(-0.4, 0, 0));
  EXPECT_GT(c, 0.0);
  EXPECT_LE(c, 0.05);
  EXPECT_LE(checker.min_clearance(), c / 2);
  EXPECT_TRUE(checker.motion_certified(ctx, at(-0.4, 0, 0), at(-10, 20, 0)));
  EXPECT_FALSE(checker.motion_certified(ctx, at(-0.4, 0, 0), at(10, 0, 0)));
}

TEST(collision_checker, the_cleared_interior_check_answers_as_the_full_one) {
  // Motions between valid poses of the office, and the thin wall at a step that sees it: with the
  // ends' clearances the interior check skips poses but must answer as the check of every pose.
  const scene s = builtin_scene();
  const collision_checker checker{s, {1.0, 100.0}};
  auto ctx = checker.make_context();
  std::size_t valid = 0, invalid = 0, i = 0;
  for (const auto& [a, b] : short_motions(s.bounds, 3000, 23, 0.3)) {
    ++i;
    if (!checker.valid(ctx, a) || !checker.valid(ctx, b)) continue;
    const bool full = checker.interior_valid(ctx, a, b);
    EXPECT_EQ(checker.interior_valid_cleared(ctx, a, b, checker.clearance(ctx, a),
                                             checker.clearance(ctx, b)),
              full)
        << "motion " << i;
    ++(full ? valid : invalid);
  }
  EXPECT_GT(valid, 20u);
  EXPECT_GT(invalid, 20u);
  EXPECT_GT(ctx.cleared_poses(), 100u);

  // Step 0.1, half the robot's side: some pose near x = -0.25 touches the wall, about 9.75 from
  // either end's pose, where the ends' clearances are about 9.65.
  const collision_checker fine{thin_wall(), {1.0, 100.0}, 0.1 / (std::sqrt(3.0) * 100 + 50 * M_PI)};
  auto fctx = fine.make_context();
  const pose a = at(-10, 0, 0), b = at(10, 0, 0);
  ASSERT_FALSE(fine.interior_valid(fctx, a, b));
  EXPECT_FALSE(
      fine.interior_valid_cleared(fctx, a, b, fine.clearance(fctx, a), fine.clearance(fctx, b)));
  EXPECT_GT(fctx.cleared_poses(), 5u);  // those it met before the contact
}
