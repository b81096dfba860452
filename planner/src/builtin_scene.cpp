// SPDX-License-Identifier: BSD-3-Clause
// The built-in office scene (see scene.hpp): made in code so the planner runs without mesh files.
#include "cknn/planner/scene.hpp"

namespace cknn::planner {

scene builtin_scene() {
  using v3 = Eigen::Vector3d;
  scene s;
  s.name = "builtin-office";
  // Three 40 x 40 rooms along x, 20 high; the walls reach well above and below the sampled volume
  // so that no path goes round them.
  s.bounds = Eigen::AlignedBox3d(v3{0, 0, 0}, v3{120, 40, 20});
  constexpr double lo_z = -10, hi_z = 30, t = 2;  // wall extent in z, wall thickness
  mesh& env = s.environment;
  add_box(env, {-t, -t, lo_z}, {0, 40 + t, hi_z});         // west
  add_box(env, {120, -t, lo_z}, {120 + t, 40 + t, hi_z});  // east
  add_box(env, {0, -t, lo_z}, {120, 0, hi_z});             // south
  add_box(env, {0, 40, lo_z}, {120, 40 + t, hi_z});        // north
  add_box(env, {0, 0, lo_z}, {120, 40, 0});                // floor
  add_box(env, {0, 0, 20}, {120, 40, hi_z});               // ceiling
  // Inner wall at x = 40 with a 10 x 16 doorway at y in [15, 25]; at x = 80 one at y in [26, 36].
  auto wall_with_door = [&](double x, double door_lo, double door_hi) {
    add_box(env, {x - t / 2, 0, 0}, {x + t / 2, door_lo, 20});
    add_box(env, {x - t / 2, door_hi, 0}, {x + t / 2, 40, 20});
    add_box(env, {x - t / 2, door_lo, 16}, {x + t / 2, door_hi, 20});
  };
  wall_with_door(40, 15, 25);
  wall_with_door(80, 26, 36);
  // An office desk in the middle room, in the way of the straight line between the doors.
  add_box(env, {55, 14, 0}, {65, 30, 8});

  // The robot: an L of a 12 x 3 x 3 bar along x and a 3 x 8 x 3 leg along y. It passes a doorway
  // only with the bar roughly along the wall's normal.
  mesh& robot = s.robot;
  add_box(robot, {-6, -1.5, -1.5}, {6, 1.5, 1.5});
  add_box(robot, {3, 1.5, -1.5}, {6, 9.5, 1.5});
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& v : robot.vertices) sum += v;
  s.robot_reference = sum / double(robot.vertices.size());
  for (auto& v : robot.vertices) v -= s.robot_reference;

  s.start.position = {12, 8, 6};
  s.goal.position = {108, 32, 6};
  return s;
}

}  // namespace cknn::planner
