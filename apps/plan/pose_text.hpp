#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// The text forms of cknn-plan's --start, --goal and --bounds: comma-separated numbers, a pose as
// x,y,z,qw,qx,qy,qz (position, then a unit quaternion w first) and bounds as
// xmin,ymin,zmin,xmax,ymax,zmax. Each parser returns an empty string and sets its output, or
// returns what is wrong with the text (for CLI11 to print after the option's name).
// A quaternion within 1e-3 of unit length is normalised; one further off is rejected.
// Thread contract: plain functions.
#include <Eigen/Geometry>
#include <cerrno>
#include <cknn/planner/scene.hpp>
#include <cmath>
#include <cstddef>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

namespace cknn::planner::apps {

inline constexpr double quaternion_norm_tolerance = 1e-3;

/// Splits text at commas into exactly `count` finite numbers.
inline std::string parse_numbers(const std::string& text, std::size_t count, const char* form,
                                 std::vector<double>& out) {
  out.clear();
  if (text.empty() || text.back() == ',')
    return "'' is not a number (expected " + std::string(form) + ")";
  std::stringstream in(text);
  for (std::string field; std::getline(in, field, ',');) {
    const char* begin = field.c_str();
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(begin, &end);
    while (*end == ' ') ++end;
    if (end == begin || *end != '\0' || errno == ERANGE)
      return "'" + field + "' is not a number (expected " + form + ")";
    if (!std::isfinite(v)) return "'" + field + "' is not finite (expected " + form + ")";
    out.push_back(v);
  }
  if (out.size() != count)
    return "expected " + std::to_string(count) + " numbers " + form + ", got " +
           std::to_string(out.size()) + " in '" + text + "'";
  return {};
}

/// x,y,z,qw,qx,qy,qz into p, the quaternion normalised.
inline std::string parse_pose(const std::string& text, pose& p) {
  std::vector<double> v;
  if (std::string e = parse_numbers(text, 7, "x,y,z,qw,qx,qy,qz", v); !e.empty()) return e;
  const Eigen::Quaterniond q(v[3], v[4], v[5], v[6]);
  if (!(std::abs(q.norm() - 1) <= quaternion_norm_tolerance)) {
    std::ostringstream msg;
    msg << "the quaternion qw,qx,qy,qz = " << v[3] << ',' << v[4] << ',' << v[5] << ',' << v[6]
        << " has length " << q.norm() << ", not 1 within " << quaternion_norm_tolerance;
    return msg.str();
  }
  p.position = {v[0], v[1], v[2]};
  p.orientation = q.normalized();
  return {};
}

/// xmin,ymin,zmin,xmax,ymax,zmax into b, each min below its max.
inline std::string parse_bounds(const std::string& text, Eigen::AlignedBox3d& b) {
  std::vector<double> v;
  if (std::string e = parse_numbers(text, 6, "xmin,ymin,zmin,xmax,ymax,zmax", v); !e.empty())
    return e;
  const Eigen::Vector3d lo{v[0], v[1], v[2]}, hi{v[3], v[4], v[5]};
  if (!(lo.array() < hi.array()).all())
    return "each minimum must be below its maximum, got '" + text + "'";
  b = Eigen::AlignedBox3d(lo, hi);
  return {};
}

}  // namespace cknn::planner::apps
