// SPDX-License-Identifier: BSD-3-Clause
// FCL collision checking (see collision.hpp).
#include "cknn/planner/collision.hpp"

#include <fcl/narrowphase/collision.h>
#include <fcl/narrowphase/distance.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace cknn::planner {

double distance(const metric_weights& w, const pose& a, const pose& b) {
  // acos|a.b| in the stable form 2 asin(|a - s b| / 2), s = sign(a.b) (acos loses half the digits
  // near 0).
  const Eigen::Vector4d qa = a.orientation.coeffs(), qb = b.orientation.coeffs();
  const double s = qa.dot(qb) < 0 ? -1.0 : 1.0;
  const double angle = 2 * std::asin(std::min(1.0, (qa - s * qb).norm() / 2));
  return w.position * (a.position - b.position).norm() + w.rotation * angle;
}

pose interpolate(const pose& a, const pose& b, double t) {
  pose p;
  p.position = a.position + t * (b.position - a.position);
  p.orientation = a.orientation.slerp(t, b.orientation).normalized();  // Eigen: the shorter arc
  return p;
}

namespace {

void place(fcl::CollisionObjectd& o, const pose& p) {
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.linear() = p.orientation.toRotationMatrix();
  tf.translation() = p.position;
  o.setTransform(tf);
}

std::shared_ptr<fcl::CollisionGeometryd> make_model(const mesh& m, const char* what) {
  if (m.triangles.empty())
    throw std::invalid_argument(std::string("cknn::planner::collision_checker: the ") + what +
                                " mesh has no triangle");
  std::vector<fcl::Vector3d> points(m.vertices.begin(), m.vertices.end());
  std::vector<fcl::Triangle> tris;
  tris.reserve(m.triangles.size());
  for (const auto& t : m.triangles)
    tris.emplace_back(static_cast<std::size_t>(t[0]), static_cast<std::size_t>(t[1]),
                      static_cast<std::size_t>(t[2]));
  auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
  model->beginModel(static_cast<int>(tris.size()), static_cast<int>(points.size()));
  model->addSubModel(points, tris);
  model->endModel();
  model->computeLocalAABB();
  return model;
}

}  // namespace

collision_checker::context::context(std::shared_ptr<fcl::CollisionGeometryd> robot)
    : robot_(std::make_unique<fcl::CollisionObjectd>(std::move(robot))) {}

collision_checker::collision_checker(const scene& s, metric_weights w, double resolution_fraction)
    : weights_(w), bounds_(s.bounds) {
  if (!(resolution_fraction > 0 && resolution_fraction <= 1))
    throw std::invalid_argument("cknn::planner::collision_checker: resolution fraction " +
                                std::to_string(resolution_fraction) + " is not in (0, 1]");
  extent_ = w.position * s.bounds.diagonal().norm() + w.rotation * std::numbers::pi / 2;
  resolution_ = resolution_fraction * extent_;
  for (const auto& v : s.robot.vertices) robot_radius_ = std::max(robot_radius_, v.norm());
  robot_model_ = make_model(s.robot, "robot");
  environment_model_ = make_model(s.environment, "environment");
  environment_ = std::make_unique<fcl::CollisionObjectd>(environment_model_);
  environment_->computeAABB();
  // Every motion leaves the start or reaches the goal, so a floor above their clearance would
  // reject them all (OMPL.app's Home starts 0.79 from the table, below its 1e-3 diagonal of 1.01).
  min_clearance_ = 1e-3 * s.bounds.diagonal().norm();
  lowest_floor_ = 1e-6 * s.bounds.diagonal().norm();
  auto ctx = make_context();
  for (const pose& end : {s.start, s.goal})
    if (const double c = clearance(ctx, end); c > 0)
      min_clearance_ = std::min(min_clearance_, c / 2);
  lowest_floor_ = std::min(lowest_floor_, min_clearance_);
}

bool collision_checker::valid(context& ctx, const pose& p) const {
  if (!bounds_.contains(p.position)) return false;
  ++ctx.state_checks_;
  place(*ctx.robot_, p);
  fcl::CollisionRequestd request;  // first contact only
  fcl::CollisionResultd result;
  fcl::collide(ctx.robot_.get(), environment_.get(), request, result);
  return !result.isCollision();
}

double collision_checker::clearance(context& ctx, const pose& p) const {
  ++ctx.distance_queries_;
  place(*ctx.robot_, p);
  // An approximate query prunes far more: FCL's result d then satisfies d <= (1 + rel_err) * true
  // distance, so d / (1 + rel_err) is a lower bound, which is all certification needs.
  constexpr double rel_err = 0.25;
  fcl::DistanceRequestd request;
  request.rel_err = rel_err;
  fcl::DistanceResultd result;
  fcl::distance(ctx.robot_.get(), environment_.get(), request, result);
  return std::max(0.0, result.min_distance / (1 + rel_err));
}

double collision_checker::sweep(const pose& a, const pose& b) const {
  // A point at distance r from the reference point moves along an arc of r * angle under the
  // slerp, and the reference point |p_b - p_a| under the lerp.
  const Eigen::Vector4d qa = a.orientation.coeffs(), qb = b.orientation.coeffs();
  const double s = qa.dot(qb) < 0 ? -1.0 : 1.0;
  const double angle =
      4 * std::asin(std::min(1.0, (qa - s * qb).norm() / 2));  // full rotation angle
  return (b.position - a.position).norm() + robot_radius_ * angle;
}

bool collision_checker::motion_certified(context& ctx, const pose& a, const pose& b,
                                         double clearance_a, double clearance_b) const {
  return certify(ctx, a, b, clearance_a, clearance_b, min_clearance_) == certification::certified;
}

double collision_checker::certified_floor(context& ctx, const pose& a, const pose& b) const {
  const double ca = clearance(ctx, a), cb = clearance(ctx, b);
  for (double floor = min_clearance_; floor >= lowest_floor_; floor /= 8)
    switch (certify(ctx, a, b, ca, cb, floor)) {
      case certification::certified:
        return floor;
      case certification::contact:
        return 0;
      case certification::too_close:
        break;
    }
  return 0;
}

collision_checker::certification collision_checker::certify(context& ctx, const pose& a,
                                                            const pose& b, double clearance_a,
                                                            double clearance_b,
                                                            double floor) const {
  if (!bounds_.contains(a.position) || !bounds_.contains(b.position))
    return certification::contact;  // convex: the rest is in
  if (!(clearance_a > 0) || !(clearance_b > 0)) return certification::contact;
  if (clearance_a < floor || clearance_b < floor) return certification::too_close;
  const double sweep = this->sweep(a, b);
  struct piece {
    double t0, c0, t1, c1;
  };
  std::vector<piece> todo{{0.0, clearance_a, 1.0, clearance_b}};
  while (!todo.empty()) {
    const piece p = todo.back();
    todo.pop_back();
    // No robot point moves more than (t1 - t0) * sweep over the piece, and every point starts at
    // least c0 (ends at least c1) away: if c0 + c1 covers that, no contact fits in between.
    if (p.c0 + p.c1 >= (p.t1 - p.t0) * sweep) continue;
    const double tm = (p.t0 + p.t1) / 2;
    const double cm = clearance(ctx, interpolate(a, b, tm));
    if (!(cm > 0)) return certification::contact;
    if (cm < floor) return certification::too_close;
    todo.push_back({p.t0, p.c0, tm, cm});
    todo.push_back({tm, cm, p.t1, p.c1});
  }
  return certification::certified;
}

bool collision_checker::motion_valid(context& ctx, const pose& a, const pose& b,
                                     double step) const {
  if (!(step > 0))
    throw std::invalid_argument("cknn::planner::motion_valid: step must be positive");
  return valid(ctx, b) && interior_valid(ctx, a, b, step);
}

bool collision_checker::motion_valid_cleared(context& ctx, const pose& a, const pose& b,
                                             double clearance_a) const {
  return valid(ctx, b) && interior_valid_cleared(ctx, a, b, clearance_a, 0.0);
}

bool collision_checker::interior_valid(context& ctx, const pose& a, const pose& b,
                                       double step) const {
  if (!(step > 0))
    throw std::invalid_argument("cknn::planner::interior_valid: step must be positive");
  return interior_valid_except(ctx, a, b, step, [](double) { return false; });
}

bool collision_checker::interior_valid_cleared(context& ctx, const pose& a, const pose& b,
                                               double clearance_a, double clearance_b) const {
  // Without a positive clearance no pose can be cleared: the plain check, without the sweep.
  if (!(clearance_a > 0) && !(clearance_b > 0)) return interior_valid(ctx, a, b, resolution_);
  const double s = sweep(a, b);
  // Every robot point at t lies within t s of where it was at a, where the robot keeps at least
  // clearance_a from everything: a contact at t needs t s >= clearance_a (and b alike).
  return interior_valid_except(ctx, a, b, resolution_, [&](double t) {
    const bool cleared = t * s < clearance_a || (1 - t) * s < clearance_b;
    ctx.cleared_poses_ += cleared;
    return cleared;
  });
}

template <class Skip>
bool collision_checker::interior_valid_except(context& ctx, const pose& a, const pose& b,
                                              double step, Skip skip) const {
  const double d = distance(weights_, a, b);
  const auto segments = static_cast<long>(std::ceil(d / step));
  // Index i = stride x odd, for the strides 2^j from the largest below segments down to 1: every
  // interior index 1 .. segments - 1 exactly once, coarse to fine.
  long top = 1;
  while (2 * top < segments) top *= 2;
  for (long stride = top; stride >= 1; stride /= 2)
    for (long i = stride; i < segments; i += 2 * stride) {
      const double t = double(i) / double(segments);
      if (!skip(t) && !valid(ctx, interpolate(a, b, t))) return false;
    }
  return true;
}

}  // namespace cknn::planner
