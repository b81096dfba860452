// SPDX-License-Identifier: BSD-3-Clause
// PRRT*: returned paths re-verified at a finer resolution; no cycles and exact cost consistency
// after multi-threaded runs with every nearest-neighbour structure; bad options rejected.
#include <gtest/gtest.h>

#include <cknn/planner/prrt_star.hpp>
#include <cknn/planner/scene.hpp>
#include <deque>
#include <filesystem>
#include <random>
#include <string>
#include <vector>

namespace fs = std::filesystem;
using namespace cknn::planner;

namespace {

/// Checks a returned path: it starts at the start, ends at the goal, every motion is valid at a
/// quarter of the planning resolution, and its length is the reported best cost.
void verify_path(const prrt_star& planner, const scene& s, const prrt_result& r) {
  ASSERT_TRUE(r.solved);
  ASSERT_GE(r.path.size(), 2u);
  const collision_checker& checker = planner.checker();
  const metric_weights& w = checker.weights();
  EXPECT_EQ(distance(w, r.path.front(), s.start), 0.0);
  EXPECT_LT(distance(w, r.path.back(), s.goal), 1e-9);
  auto ctx = checker.make_context();
  EXPECT_TRUE(checker.valid(ctx, r.path.front()));
  double length = 0;
  for (std::size_t i = 1; i < r.path.size(); ++i) {
    EXPECT_TRUE(checker.motion_valid(ctx, r.path[i - 1], r.path[i], checker.resolution() / 4))
        << "segment " << i << " of " << r.path.size() - 1;
    length += distance(w, r.path[i - 1], r.path[i]);
  }
  EXPECT_NEAR(length, r.best_cost, 1e-6 * r.best_cost);
}

prrt_options quick(const std::string& nn, std::size_t threads, double seconds, std::uint64_t seed) {
  prrt_options o;
  o.nn = nn;
  o.threads = threads;
  o.time_limit = seconds;
  o.seed = seed;
  return o;
}

}  // namespace

TEST(prrt_star, solves_the_builtin_office_with_a_path_that_reverifies) {
  const scene s = builtin_scene();
  prrt_options o =
      quick("cknn", 2, 90, 1);  // a generous cap for sanitizer builds; typically < 10 s
  o.stop_on_solution = true;
  prrt_star planner{s, o};
  const prrt_result r = planner.solve();
  ASSERT_TRUE(r.solved) << "seed 1, " << r.samples << " samples";
  // Stopped at the first solution whose path certifies, well before the time cap.
  EXPECT_LT(r.elapsed, o.time_limit);
  verify_path(planner, s, r);
  // By default the returned path is certified continuous, motion by motion.
  EXPECT_TRUE(r.path_certified);
  EXPECT_GT(r.path_floor, 0.0);
  auto ctx = planner.checker().make_context();
  for (std::size_t i = 1; i < r.path.size(); ++i)
    EXPECT_GT(planner.checker().certified_floor(ctx, r.path[i - 1], r.path[i]), 0.0);
  EXPECT_EQ(planner.check_tree(), "");
  // The convergence record: times and samples never fall, the best cost never rises.
  for (std::size_t i = 1; i < r.convergence.size(); ++i) {
    EXPECT_GE(r.convergence[i].time, r.convergence[i - 1].time);
    EXPECT_GE(r.convergence[i].samples, r.convergence[i - 1].samples);
    EXPECT_LE(r.convergence[i].best_cost, r.convergence[i - 1].best_cost);
  }
  EXPECT_EQ(r.convergence.back().best_cost, r.best_cost);
  EXPECT_GE(r.first_solution_time, 0.0);
  EXPECT_LE(r.first_solution_time, r.elapsed);
}

/// Every structure, more threads than cores (so threads interleave mid-operation): the tree is a
/// tree with exact costs, and its size is what the structure holds.
class prrt_star_with : public ::testing::TestWithParam<std::string> {};

TEST_P(prrt_star_with, leaves_an_acyclic_tree_with_consistent_costs) {
  const scene s = builtin_scene();
  prrt_options o = quick(GetParam(), 4, 30, 7);
  o.max_samples = 16000;
  prrt_star planner{s, o};
  const prrt_result r = planner.solve();
  EXPECT_EQ(planner.check_tree(), "") << "nn " << GetParam() << ", seed 7";
  EXPECT_EQ(planner.nodes().size(), r.nodes);
  EXPECT_EQ(r.convergence.back().tree_size, r.nodes);
  EXPECT_EQ(r.samples, o.max_samples);
  EXPECT_GT(r.rewires, 0u);
  if (r.solved) verify_path(planner, s, r);
}

TEST_P(prrt_star_with, ranged_k_nearest_answers_as_the_ball_cut_to_k) {
  // The neighbourhood query: the k nearest within a radius, from the structure's ranged query
  // (or the default), must be the ball's nodes, nearest first, cut to k.
  const metric_weights w{1.0, 100.0};
  const auto index = make_nn_index(GetParam(), w);
  std::deque<node> nodes;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-50, 50);
  std::int64_t wait = 0;
  for (int i = 0; i < 2000; ++i) {
    pose p;
    p.position = {u(rng), u(rng), u(rng)};
    p.orientation = Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized();
    index->insert(&nodes.emplace_back(p, false), wait);
  }
  std::vector<nn_neighbor> ball, ranged;
  std::size_t cut = 0;
  for (int q = 0; q < 50; ++q) {
    const se3_key key{Eigen::Vector3d(u(rng), u(rng), u(rng)),
                      Eigen::Quaterniond(u(rng), u(rng), u(rng), u(rng)).normalized()};
    for (const std::size_t k : {std::size_t{1}, std::size_t{10}, std::size_t{100}}) {
      index->nearest_r(key, 120.0, ball, wait);
      index->nearest_k_within(key, k, 120.0, ranged, wait);
      cut += ball.size() > k;
      if (ball.size() > k) ball.resize(k);
      ASSERT_EQ(ranged.size(), ball.size()) << "query " << q << ", k " << k;
      for (std::size_t i = 0; i < ball.size(); ++i) EXPECT_EQ(ranged[i].value, ball[i].value);
    }
  }
  EXPECT_GT(cut, 20u);  // the radius holds more than k often enough to test the cut
}

INSTANTIATE_TEST_SUITE_P(all_structures, prrt_star_with, ::testing::ValuesIn(nn_index_names()),
                         [](const auto& param_info) {
                           std::string n = param_info.param;
                           for (char& c : n)
                             if (c == '-') c = '_';
                           return n;
                         });

TEST(prrt_star, r_nearest_rewiring_keeps_the_tree_consistent) {
  const scene s = builtin_scene();
  prrt_options o = quick("cknn", 3, 30, 3);
  o.r_nearest = true;
  o.max_samples = 16000;
  prrt_star planner{s, o};
  const prrt_result r = planner.solve();
  EXPECT_EQ(planner.check_tree(), "");
  EXPECT_EQ(planner.nodes().size(), r.nodes);
}

TEST(prrt_star, quick_first_keeps_the_nodes_and_searches_fewer_neighbours) {
  // One thread, one seed, one sample budget: a node's state depends only on the samples and their
  // nearest nodes, so the smaller neighbourhood before the first solution changes parents and
  // costs, not the nodes nor the sample that first reaches the goal. Per sample, the k_rrg
  // nearest are a subset of the full neighbourhood (OMPL's k within the range, with the k_rrg
  // nearest besides), so quick_first searches fewer neighbours in all. That holds with
  // nearest_only: otherwise whether a state blocked from its nearest node is kept depends on
  // the neighbours it may try.
  const scene s = builtin_scene();
  prrt_options o = quick("cknn", 1, 90, 5);
  o.nearest_only = true;
  o.stop_on_solution = true;
  const prrt_result first = prrt_star{s, o}.solve();
  ASSERT_TRUE(first.solved) << "seed 5";
  o.stop_on_solution = false;
  o.max_samples = first.first_solution_samples + 500;  // a little optimisation after the goal
  prrt_star full{s, o};
  const prrt_result a = full.solve();
  o.quick_first = true;
  prrt_star quick_first{s, o};
  const prrt_result b = quick_first.solve();
  ASSERT_TRUE(a.solved && b.solved);
  EXPECT_EQ(b.first_solution_samples, first.first_solution_samples);
  EXPECT_EQ(a.first_solution_samples, first.first_solution_samples);
  EXPECT_EQ(b.nodes, a.nodes);
  EXPECT_LT(b.neighbours, a.neighbours);
  verify_path(quick_first, s, b);
  EXPECT_EQ(quick_first.check_tree(), "");
}

TEST(prrt_star, quick_first_under_threads_switches_neighbourhoods_and_keeps_the_tree_consistent) {
  // Threads read the goal list to pick the neighbourhood while another links the goal: the
  // switch happens mid-run, and the tree stays a tree with exact costs. The goal sits in the
  // start's room, in reach of the start along a free straight motion, so one of the first goal
  // samples (1 in 100, about a hundred samples in) links it and the threads draw thousands of
  // samples past the switch (the odds that none of the first 3000 samples is a goal sample,
  // 0.99^3000, are below e^-30). Stopping on the solution instead would leave it to the
  // scheduler whether any thread draws one more sample before the stop.
  scene s = builtin_scene();
  s.goal.position = {28, 28, 6};
  prrt_options o = quick("cknn", 3, 90, 4);  // a generous cap for sanitizer builds; typically < 1 s
  o.quick_first = true;
  o.goal_bias = 0.01;
  o.max_samples = 6000;
  prrt_star planner{s, o};
  const prrt_result r = planner.solve();
  ASSERT_TRUE(r.solved) << "seed 4, " << r.samples << " samples";
  EXPECT_LT(r.first_solution_samples, r.samples / 2) << "samples on both sides of the switch";
  EXPECT_EQ(planner.check_tree(), "");
  verify_path(planner, s, r);
}

TEST(prrt_star, solves_cubicles_with_a_path_that_reverifies) {
  const fs::path dir = CKNN_OMPLAPP_DIR;
  if (!fs::exists(dir / "cubicles.cfg")) GTEST_SKIP() << "no " << dir.string();
  const scene s = load_scene(dir / "cubicles.cfg");
  prrt_options o = quick("cknn", 2, 60, 2);
  o.stop_on_solution = true;
  prrt_star planner{s, o};
  const prrt_result r = planner.solve();
  ASSERT_TRUE(r.solved) << "seed 2";
  verify_path(planner, s, r);
  EXPECT_EQ(planner.check_tree(), "");
}

TEST(prrt_star, rejects_bad_options_and_invalid_starts) {
  const scene s = builtin_scene();
  EXPECT_THROW((prrt_star{s, quick("kd-forest", 1, 1, 1)}), std::invalid_argument);
  EXPECT_THROW((prrt_star{s, quick("cknn", 1, 0, 1)}), std::invalid_argument);
  prrt_options bad_range = quick("cknn", 1, 1, 1);
  bad_range.range_fraction = 0;
  EXPECT_THROW((prrt_star{s, bad_range}), std::invalid_argument);
  scene blocked = s;
  blocked.start.position = {40, 5, 6};  // inside a wall
  try {
    prrt_star planner{blocked, quick("cknn", 1, 1, 1)};
    ADD_FAILURE() << "a start in collision was accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("start"), std::string::npos) << e.what();
  }
}

TEST(prrt_star, certified_planning_leaves_a_start_closer_than_the_clearance_floor) {
  // OMPL.app's Home starts 0.79 from the table, below 1e-3 of its diagonal (1.01): with a fixed
  // floor no edge from the start certified and the tree never grew. Here the robot starts 0.05
  // from a wall (the floor would be 0.173).
  scene s;
  s.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(-50, -50, -50), Eigen::Vector3d(50, 50, 50));
  add_box(s.environment, {-0.25, -40, -40}, {0.25, 40, 40});
  add_box(s.robot, {-0.1, -0.1, -0.1}, {0.1, 0.1, 0.1});
  s.start.position = {-0.4, 0, 0};
  s.goal.position = {-20, 20, 10};
  prrt_options o = quick("cknn", 1, 60, 3);
  o.max_samples = 3000;
  o.certify = certify_mode::edges;
  prrt_star planner{s, o};
  const prrt_result r = planner.solve();
  EXPECT_GT(r.nodes, 100u);
  EXPECT_TRUE(r.path_certified);
  verify_path(planner, s, r);
  EXPECT_EQ(planner.check_tree(), "");
}

TEST(prrt_star, path_certification_repairs_a_path_the_coarse_step_lets_through_a_wall) {
  // A 0.5-thick wall between start and goal, and a motion step of about 33 (a tenth of the
  // extent): the sampled check jumps through the wall, so the uncertified planner's path crosses
  // it. Certifying the path refutes those motions and repairs them round the wall's edges.
  scene s;
  s.bounds = Eigen::AlignedBox3d(Eigen::Vector3d(-50, -50, -50), Eigen::Vector3d(50, 50, 50));
  add_box(s.environment, {-0.25, -40, -40}, {0.25, 40, 40});
  add_box(s.robot, {-0.1, -0.1, -0.1}, {0.1, 0.1, 0.1});
  s.start.position = {-10, 0, 0};
  s.goal.position = {10, 0, 0};
  prrt_options o = quick("cknn", 1, 60, 2);
  o.max_samples = 4000;
  o.resolution_fraction = 0.1;
  o.certify = certify_mode::none;
  prrt_star sampled{s, o};
  const prrt_result a = sampled.solve();
  ASSERT_TRUE(a.solved);
  auto ctx = sampled.checker().make_context();
  bool crosses = false;
  for (std::size_t i = 1; i < a.path.size(); ++i)
    crosses = crosses || sampled.checker().certified_floor(ctx, a.path[i - 1], a.path[i]) == 0;
  EXPECT_TRUE(crosses) << "the uncertified path should pass through the wall";

  o.certify = certify_mode::path;
  prrt_star certified{s, o};
  const prrt_result b = certified.solve();
  ASSERT_TRUE(b.solved);
  EXPECT_TRUE(b.path_certified);
  EXPECT_GT(b.path_repairs, 0u);
  EXPECT_EQ(a.nodes, b.nodes);  // the same tree until the repair
  for (std::size_t i = 1; i < b.path.size(); ++i) {
    EXPECT_GT(certified.checker().certified_floor(ctx, b.path[i - 1], b.path[i]), 0.0) << i;
    EXPECT_TRUE(certified.checker().motion_valid(ctx, b.path[i - 1], b.path[i], 0.1)) << i;
  }
  EXPECT_NEAR(
      b.best_cost,
      [&] {
        double length = 0;
        for (std::size_t i = 1; i < b.path.size(); ++i)
          length += distance(certified.checker().weights(), b.path[i - 1], b.path[i]);
        return length;
      }(),
      1e-6 * b.best_cost);
  EXPECT_EQ(certified.check_tree(), "");
}
