// SPDX-License-Identifier: BSD-3-Clause
// Scene loading: the built-in office, OMPL.app's Home and Cubicles against the facts measured in
// ../shared/scenarios/omplapp/README.md (skipped where that folder is absent), and bad files.
#include <gtest/gtest.h>

#include <cknn/planner/collision.hpp>
#include <cknn/planner/scene.hpp>
#include <filesystem>
#include <fstream>
#include <string>

namespace fs = std::filesystem;
using namespace cknn::planner;

namespace {

const fs::path omplapp_dir = CKNN_OMPLAPP_DIR;

#define SKIP_WITHOUT_OMPLAPP() \
  if (!fs::exists(omplapp_dir / "Home.cfg")) GTEST_SKIP() << "no " << omplapp_dir.string()

Eigen::Vector3d mean_vertex(const mesh& m) {
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& v : m.vertices) sum += v;
  return sum / double(m.vertices.size());
}

void expect_near_box(const Eigen::AlignedBox3d& box, const Eigen::Vector3d& lo,
                     const Eigen::Vector3d& hi, double tol) {
  for (int i = 0; i < 3; ++i) {
    EXPECT_NEAR(box.min()[i], lo[i], tol) << "axis " << i;
    EXPECT_NEAR(box.max()[i], hi[i], tol) << "axis " << i;
  }
}

bool state_valid(const scene& s, const pose& p) {
  const collision_checker checker{s, {1.0, 100.0}};
  auto ctx = checker.make_context();
  return checker.valid(ctx, p);
}

/// A scratch folder with a problem file whose [problem] section is `body`.
fs::path write_cfg(const std::string& name, const std::string& body) {
  const fs::path dir = fs::temp_directory_path() / ("cknn_scene_test_" + name);
  fs::create_directories(dir);
  std::ofstream(dir / "p.cfg") << body;
  return dir / "p.cfg";
}

std::string valid_body(const std::string& robot, const std::string& world) {
  return "[problem]\nrobot = " + robot + "\nworld = " + world +
         "\nstart.x = 0\nstart.y = 0\nstart.z = 0\nstart.theta = 0\nstart.axis.x = 1\nstart.axis.y "
         "= 0\n"
         "start.axis.z = 0\ngoal.x = 1\ngoal.y = 1\ngoal.z = 1\ngoal.theta = 1.5\ngoal.axis.x = 0\n"
         "goal.axis.y = 0\ngoal.axis.z = 1\nvolume.min.x = -5\nvolume.min.y = -5\nvolume.min.z = "
         "-5\n"
         "volume.max.x = 5\nvolume.max.y = 5\nvolume.max.z = 5\n";
}

/// The message of the scene_error that loading `cfg` throws ("" if none).
std::string load_error(const fs::path& cfg) {
  try {
    load_scene(cfg);
  } catch (const scene_error& e) {
    return e.what();
  }
  return "";
}

}  // namespace

TEST(builtin_scene, has_an_office_an_l_shaped_robot_and_valid_start_and_goal) {
  const scene s = builtin_scene();
  EXPECT_EQ(s.environment.triangles.size(), 13u * 12u);  // 13 boxes
  EXPECT_EQ(s.robot.triangles.size(), 2u * 12u);
  EXPECT_LT(mean_vertex(s.robot).norm(), 1e-12);  // centred on its mean vertex
  EXPECT_TRUE(s.bounds.contains(s.start.position));
  EXPECT_TRUE(s.bounds.contains(s.goal.position));
  EXPECT_TRUE(state_valid(s, s.start));
  EXPECT_TRUE(state_valid(s, s.goal));
}

TEST(builtin_scene, walls_and_the_doorway_width_constrain_the_robot) {
  const scene s = builtin_scene();
  pose in_wall;
  in_wall.position = {40, 5, 6};  // inside the wall at x = 40, away from its doorway
  EXPECT_FALSE(state_valid(s, in_wall));
  // In the robot frame the bar spans x [-8.25, 3.75] and the leg y [-1.25, 6.75]: the L is 11
  // wide, more than the 10-wide doorway, so it passes only with the leg turned up (rotation about
  // x).
  pose through_door;
  through_door.position = {40, 20, 6};
  through_door.orientation =
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()));
  EXPECT_TRUE(state_valid(s, through_door));
  pose upright = through_door;
  upright.orientation = Eigen::Quaterniond::Identity();
  EXPECT_FALSE(state_valid(s, upright));
  pose across_door;  // the 12-long bar along y, across the doorway
  across_door.position = {38, 20, 6};
  across_door.orientation =
      Eigen::Quaterniond(Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitZ()));
  EXPECT_FALSE(state_valid(s, across_door));
}

TEST(omplapp_scene, home_matches_the_measured_facts) {
  SKIP_WITHOUT_OMPLAPP();
  const scene s = load_scene(omplapp_dir / "Home.cfg");
  EXPECT_EQ(s.environment.triangles.size(), 696u);
  EXPECT_EQ(s.environment.dropped_primitives, 336u);
  EXPECT_EQ(s.robot.triangles.size(), 120u);
  EXPECT_EQ(s.robot.dropped_primitives, 60u);
  expect_near_box(s.bounds, {-383.802642822, -371.469055176, -0.196851730347},
                  {324.997131348, 337.893371582, 142.332290649}, 1e-9);
  // The flattened environment spans the cfg volume: node transforms and up-axis applied.
  expect_near_box(s.environment.bounding_box(), s.bounds.min(), s.bounds.max(), 0.01);
  EXPECT_LT(mean_vertex(s.robot).norm(), 1e-9);
  EXPECT_TRUE(s.start.position.isApprox(Eigen::Vector3d(252.95, -214.95, 46.19)));
  EXPECT_TRUE(s.goal.position.isApprox(Eigen::Vector3d(262.95, 75.05, 46.19)));
  EXPECT_TRUE(s.start.orientation.isApprox(Eigen::Quaterniond::Identity()));
  EXPECT_TRUE(state_valid(s, s.start));
  EXPECT_TRUE(state_valid(s, s.goal));
}

TEST(omplapp_scene, cubicles_matches_the_measured_facts) {
  SKIP_WITHOUT_OMPLAPP();
  const scene s = load_scene(omplapp_dir / "cubicles.cfg");
  EXPECT_EQ(s.environment.triangles.size(), 626u);
  EXPECT_EQ(s.robot.triangles.size(), 40u);
  expect_near_box(s.bounds, {-508.88, -230.13, -123.75}, {319.62, 531.87, 101.0}, 1e-9);
  expect_near_box(s.environment.bounding_box(), s.bounds.min(), s.bounds.max(), 0.01);
  EXPECT_TRUE(s.start.position.isApprox(Eigen::Vector3d(-4.96, -40.62, 70.57)));
  EXPECT_TRUE(s.goal.position.isApprox(Eigen::Vector3d(200, -40.62, 70.57)));
  EXPECT_TRUE(state_valid(s, s.start));
  EXPECT_TRUE(state_valid(s, s.goal));
}

TEST(omplapp_scene, axis_angle_poses_become_quaternions) {
  SKIP_WITHOUT_OMPLAPP();
  const fs::path cfg =
      write_cfg("axis_angle", valid_body((omplapp_dir / "cubicles_robot.dae").string(),
                                         (omplapp_dir / "cubicles_env.dae").string()));
  const scene s = load_scene(cfg);
  const Eigen::Quaterniond expected(Eigen::AngleAxisd(1.5, Eigen::Vector3d::UnitZ()));
  EXPECT_NEAR(std::abs(s.goal.orientation.coeffs().dot(expected.coeffs())), 1.0, 1e-12);
}

TEST(scene_errors, a_missing_problem_file_is_named) {
  const std::string msg = load_error("/nonexistent/dir/none.cfg");
  EXPECT_NE(msg.find("/nonexistent/dir/none.cfg"), std::string::npos) << msg;
  EXPECT_NE(msg.find("does not exist"), std::string::npos) << msg;
}

TEST(scene_errors, a_missing_key_is_named) {
  std::string body = valid_body("r.dae", "w.dae");
  body.erase(body.find("goal.y = 1\n"), 11);
  const fs::path cfg = write_cfg("missing_key", body);
  const std::string msg = load_error(cfg);
  EXPECT_NE(msg.find(cfg.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("'goal.y'"), std::string::npos) << msg;
}

TEST(scene_errors, a_non_numeric_value_is_named) {
  std::string body = valid_body("r.dae", "w.dae");
  body.replace(body.find("start.z = 0"), 11, "start.z = abc");
  const fs::path cfg = write_cfg("nonnumeric", body);
  const std::string msg = load_error(cfg);
  EXPECT_NE(msg.find(cfg.string()), std::string::npos) << msg;
  EXPECT_NE(msg.find("start.z = 'abc'"), std::string::npos) << msg;
}

TEST(scene_errors, a_missing_mesh_is_named) {
  const fs::path cfg = write_cfg("missing_mesh", valid_body("no_robot.dae", "no_world.dae"));
  const std::string msg = load_error(cfg);
  EXPECT_NE(msg.find("no_robot.dae"), std::string::npos) << msg;
  EXPECT_NE(msg.find("does not exist"), std::string::npos) << msg;
}

TEST(scene_errors, an_unreadable_mesh_is_named) {
  const fs::path cfg = write_cfg("bad_mesh", valid_body("garbage.dae", "garbage.dae"));
  std::ofstream(cfg.parent_path() / "garbage.dae") << "this is not COLLADA\n";
  const std::string msg = load_error(cfg);
  EXPECT_NE(msg.find("garbage.dae"), std::string::npos) << msg;
}

TEST(scene_errors, a_malformed_line_is_named_with_its_number) {
  const fs::path cfg =
      write_cfg("bad_line", "[problem]\nrobot = r.dae\nthis line has no equals sign\n");
  const std::string msg = load_error(cfg);
  EXPECT_NE(msg.find(cfg.string() + ":3"), std::string::npos) << msg;
}

TEST(scene_errors, inverted_bounds_are_rejected) {
  std::string body = valid_body("r.dae", "w.dae");
  body.replace(body.find("volume.max.x = 5"), 16, "volume.max.x = -9");
  const fs::path cfg = write_cfg("inverted", body);
  const std::string msg = load_error(cfg);
  EXPECT_NE(msg.find("volume.min"), std::string::npos) << msg;
}
