#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/planner/scene.hpp -- a rigid-body SE(3) planning problem: robot and environment triangle
// meshes, start and goal poses, and the position bounds that states are sampled from.
//
// `load_scene` reads an OMPL.app problem file (`.cfg`, an INI file whose `[problem]` section names
// the robot and world COLLADA meshes, gives start/goal as position + axis-angle and the position
// bounds `volume.min.*`/`volume.max.*`). Meshes are flattened with assimp: every node transform is
// applied (parent times child), line and point primitives are dropped, and the robot's vertices are
// shifted so that its reference point -- the mean of its vertices, as OMPL.app computes it -- is
// the origin. `make_scene` builds a scene the same way from two mesh files, poses and optional
// bounds given directly (cknn-plan's --robot/--env); load_scene is a .cfg reader in front of it.
// `builtin_scene` makes an office of box walls and an L-shaped robot in code, for machines
// without mesh files. Every failure is a `scene_error` whose message names the file and the
// problem. Thread contract: a scene is a plain value; reading one from many threads is safe.
//
//   cknn::planner::scene s = cknn::planner::load_scene("Home.cfg");
//   s.environment.triangles.size();   // 696
//   cknn::planner::scene b = cknn::planner::builtin_scene();
#include <Eigen/Geometry>
#include <array>
#include <cstddef>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

namespace cknn::planner {

/// A load or parse failure; what() names the file and the problem.
class scene_error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A rigid-body pose. Eigen's quaternion constructor takes (w, x, y, z) and stores (x, y, z, w).
struct pose {
  Eigen::Vector3d position = Eigen::Vector3d::Zero();
  Eigen::Quaterniond orientation = Eigen::Quaterniond::Identity();
};

/// A triangle soup.
struct mesh {
  std::vector<Eigen::Vector3d> vertices;
  std::vector<std::array<int, 3>> triangles;  ///< indices into vertices
  std::size_t dropped_primitives = 0;         ///< faces with other than 3 indices (lines, points)

  Eigen::AlignedBox3d bounding_box() const;
};

struct scene {
  std::string name;
  mesh robot;        ///< in the robot frame: its reference point (mean vertex) is the origin
  mesh environment;  ///< in the world frame
  pose start, goal;
  Eigen::AlignedBox3d bounds;  ///< position bounds for sampling
  Eigen::Vector3d robot_reference =
      Eigen::Vector3d::Zero();  ///< subtracted from the robot's vertices
};

/// A problem before its meshes are read: what load_scene takes from a .cfg file.
struct scene_spec {
  std::string name;
  std::filesystem::path robot, environment;  ///< mesh files in any format assimp reads
  pose start, goal;  ///< poses of the robot's reference point (its mean vertex) in the world
  /// Position bounds; empty (Eigen's default) for default_bounds().
  Eigen::AlignedBox3d bounds;
  /// Prefix of the messages about poses and bounds, e.g. "Home.cfg: [problem] "; may be empty.
  std::string context;
};

/// Reads both meshes, shifts the robot's vertices so that its reference point is the origin and
/// settles the bounds. Throws: scene_error for a mesh as load_mesh, bounds empty on an axis, or a
/// start or goal position outside the bounds (the message gives the position and the bounds).
scene make_scene(const scene_spec& spec);

/// The bounds of a scene whose spec gives none: the environment's bounding box grown on every side
/// by the robot's radius (the largest distance from its reference point to one of its vertices),
/// so that the robot's reference point can reach every place where the robot touches that box.
/// `robot` is in the robot frame (as in scene::robot).
Eigen::AlignedBox3d default_bounds(const mesh& environment, const mesh& robot);

/// Loads an OMPL.app problem file; meshes are resolved relative to the file's folder.
/// Throws: scene_error for a missing or unreadable file, a missing or non-numeric key, empty or
/// inverted bounds, or as make_scene.
scene load_scene(const std::filesystem::path& cfg);

/// Loads one mesh file with every node transform applied and non-triangle primitives dropped.
/// Throws: scene_error as load_scene.
mesh load_mesh(const std::filesystem::path& file);

/// The built-in office: three rooms in a row joined by doorways, full-height box walls, and an
/// L-shaped robot that has to turn to pass; start in the first room, goal in the last.
scene builtin_scene();

/// Appends the 12 triangles of an axis-aligned box to m.
void add_box(mesh& m, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi);

}  // namespace cknn::planner
