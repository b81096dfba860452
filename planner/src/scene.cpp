// SPDX-License-Identifier: BSD-3-Clause
// Loading OMPL.app problem files and meshes, and making scenes of them (see scene.hpp).
#include "cknn/planner/scene.hpp"

#include <assimp/postprocess.h>
#include <assimp/scene.h>

#include <algorithm>
#include <assimp/Importer.hpp>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <map>
#include <sstream>

namespace cknn::planner {

Eigen::AlignedBox3d mesh::bounding_box() const {
  Eigen::AlignedBox3d box;  // empty
  for (const auto& v : vertices) box.extend(v);
  return box;
}

namespace {

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

/// The key = value pairs of one INI section; later duplicates replace earlier ones.
std::map<std::string, std::string> read_ini_section(const std::filesystem::path& file,
                                                    const std::string& wanted) {
  std::ifstream in(file);
  if (!in) throw scene_error(file.string() + ": cannot open the problem file");
  std::map<std::string, std::string> out;
  std::string line, section;
  bool seen = false;
  for (int number = 1; std::getline(in, line); ++number) {
    line = trim(line);
    if (line.empty() || line[0] == '#' || line[0] == ';') continue;
    if (line.front() == '[') {
      if (line.back() != ']')
        throw scene_error(file.string() + ":" + std::to_string(number) +
                          ": malformed section header '" + line + "'");
      section = trim(line.substr(1, line.size() - 2));
      seen = seen || section == wanted;
      continue;
    }
    const auto eq = line.find('=');
    if (eq == std::string::npos)
      throw scene_error(file.string() + ":" + std::to_string(number) +
                        ": expected 'key = value', got '" + line + "'");
    if (section == wanted) out[trim(line.substr(0, eq))] = trim(line.substr(eq + 1));
  }
  if (!seen) throw scene_error(file.string() + ": no [" + wanted + "] section");
  return out;
}

class ini_reader {
 public:
  ini_reader(std::filesystem::path file, std::map<std::string, std::string> values)
      : file_(std::move(file)), values_(std::move(values)) {}

  const std::string& text(const std::string& key) const {
    const auto it = values_.find(key);
    if (it == values_.end() || it->second.empty())
      throw scene_error(file_.string() + ": [problem] lacks the key '" + key + "'");
    return it->second;
  }
  double number(const std::string& key) const {
    const std::string& s = text(key);
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(s.c_str(), &end);
    if (end == s.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v))
      throw scene_error(file_.string() + ": [problem] " + key + " = '" + s +
                        "' is not a finite number");
    return v;
  }
  /// A pose from <prefix>.x/y/z and <prefix>.theta, <prefix>.axis.x/y/z (radians).
  pose read_pose(const std::string& prefix) const {
    pose p;
    p.position = {number(prefix + ".x"), number(prefix + ".y"), number(prefix + ".z")};
    const double theta = number(prefix + ".theta");
    const Eigen::Vector3d axis{number(prefix + ".axis.x"), number(prefix + ".axis.y"),
                               number(prefix + ".axis.z")};
    if (theta != 0.0) {
      if (!(axis.norm() > 0))
        throw scene_error(file_.string() + ": [problem] " + prefix +
                          ".axis is zero but theta is not");
      p.orientation = Eigen::Quaterniond(Eigen::AngleAxisd(theta, axis.normalized()));
    }
    return p;
  }

 private:
  std::filesystem::path file_;
  std::map<std::string, std::string> values_;
};

void flatten(const aiScene* s, const aiNode* node, const aiMatrix4x4& parent, mesh& out) {
  const aiMatrix4x4 transform = parent * node->mTransformation;  // parent times child
  for (unsigned i = 0; i < node->mNumMeshes; ++i) {
    const aiMesh* m = s->mMeshes[node->mMeshes[i]];
    const int base = static_cast<int>(out.vertices.size());
    for (unsigned v = 0; v < m->mNumVertices; ++v) {
      const aiVector3D p = transform * m->mVertices[v];
      out.vertices.emplace_back(p.x, p.y, p.z);
    }
    for (unsigned f = 0; f < m->mNumFaces; ++f) {
      const aiFace& face = m->mFaces[f];
      if (face.mNumIndices != 3) {
        ++out.dropped_primitives;
        continue;
      }
      out.triangles.push_back({base + static_cast<int>(face.mIndices[0]),
                               base + static_cast<int>(face.mIndices[1]),
                               base + static_cast<int>(face.mIndices[2])});
    }
  }
  for (unsigned c = 0; c < node->mNumChildren; ++c) flatten(s, node->mChildren[c], transform, out);
}

std::string point_text(const Eigen::Vector3d& p) {
  std::ostringstream out;
  out << std::setprecision(6) << '(' << p.x() << ", " << p.y() << ", " << p.z() << ')';
  return out.str();
}

std::string box_text(const Eigen::AlignedBox3d& b) {
  return point_text(b.min()) + ".." + point_text(b.max());
}

}  // namespace

mesh load_mesh(const std::filesystem::path& file) {
  if (!std::filesystem::is_regular_file(file))
    throw scene_error(file.string() + ": mesh file does not exist (or is not a regular file)");
  Assimp::Importer importer;
  // The post-processing OMPL.app applies; the default COLLADA up-axis handling stays on.
  const aiScene* s =
      importer.ReadFile(file.string(), aiProcess_Triangulate | aiProcess_JoinIdenticalVertices |
                                           aiProcess_SortByPType | aiProcess_OptimizeGraph |
                                           aiProcess_OptimizeMeshes);
  if (!s || !s->mRootNode)
    throw scene_error(file.string() +
                      ": assimp cannot read the mesh: " + importer.GetErrorString());
  mesh out;
  flatten(s, s->mRootNode, aiMatrix4x4(), out);
  if (out.triangles.empty()) throw scene_error(file.string() + ": the mesh holds no triangle");
  return out;
}

Eigen::AlignedBox3d default_bounds(const mesh& environment, const mesh& robot) {
  double radius = 0;
  for (const auto& v : robot.vertices) radius = std::max(radius, v.norm());
  const Eigen::AlignedBox3d box = environment.bounding_box();
  const Eigen::Vector3d grow = Eigen::Vector3d::Constant(radius);
  return {box.min() - grow, box.max() + grow};
}

scene make_scene(const scene_spec& spec) {
  scene s;
  s.name = spec.name;
  s.start = spec.start;
  s.goal = spec.goal;
  s.robot = load_mesh(spec.robot);
  s.environment = load_mesh(spec.environment);
  // OMPL.app's robot reference point: the mean of all its vertices.
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const auto& v : s.robot.vertices) sum += v;
  s.robot_reference = sum / double(s.robot.vertices.size());
  for (auto& v : s.robot.vertices) v -= s.robot_reference;
  const bool given = !spec.bounds.isEmpty();
  s.bounds = given ? spec.bounds : default_bounds(s.environment, s.robot);
  if (!(s.bounds.min().array() < s.bounds.max().array()).all())
    throw scene_error(spec.context + "the bounds " + box_text(s.bounds) + " are empty on an axis");
  for (const pose* p : {&s.start, &s.goal})
    if (!s.bounds.contains(p->position))
      throw scene_error(spec.context + (p == &s.start ? "start" : "goal") + " position " +
                        point_text(p->position) + " lies outside the bounds " + box_text(s.bounds) +
                        (given ? "" : " (the environment's box grown by the robot's radius)"));
  return s;
}

scene load_scene(const std::filesystem::path& cfg) {
  if (!std::filesystem::is_regular_file(cfg))
    throw scene_error(cfg.string() + ": problem file does not exist (or is not a regular file)");
  const ini_reader ini(cfg, read_ini_section(cfg, "problem"));
  scene_spec spec;
  spec.name = cfg.stem().string();
  spec.context = cfg.string() + ": [problem] ";
  spec.start = ini.read_pose("start");
  spec.goal = ini.read_pose("goal");
  const Eigen::Vector3d lo{ini.number("volume.min.x"), ini.number("volume.min.y"),
                           ini.number("volume.min.z")};
  const Eigen::Vector3d hi{ini.number("volume.max.x"), ini.number("volume.max.y"),
                           ini.number("volume.max.z")};
  if (!(lo.array() < hi.array()).all())
    throw scene_error(spec.context + "volume.min must be below volume.max on every axis");
  spec.bounds = Eigen::AlignedBox3d(lo, hi);
  spec.robot = cfg.parent_path() / ini.text("robot");
  spec.environment = cfg.parent_path() / ini.text("world");
  return make_scene(spec);
}

void add_box(mesh& m, const Eigen::Vector3d& lo, const Eigen::Vector3d& hi) {
  const int base = static_cast<int>(m.vertices.size());
  for (int i = 0; i < 8; ++i)
    m.vertices.emplace_back(i & 1 ? hi.x() : lo.x(), i & 2 ? hi.y() : lo.y(),
                            i & 4 ? hi.z() : lo.z());
  // Two triangles per face; corner i has bit 0 = x, bit 1 = y, bit 2 = z.
  static constexpr int faces[6][4] = {{0, 2, 6, 4}, {1, 5, 7, 3}, {0, 4, 5, 1},
                                      {2, 3, 7, 6}, {0, 1, 3, 2}, {4, 6, 7, 5}};
  for (const auto& f : faces) {
    m.triangles.push_back({base + f[0], base + f[1], base + f[2]});
    m.triangles.push_back({base + f[0], base + f[2], base + f[3]});
  }
}

}  // namespace cknn::planner
