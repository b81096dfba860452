// FCL collision checking (see collision.hpp).
#include "cknn/planner/collision.hpp"

#include <fcl/narrowphase/collision.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>
#include <string>
#include <vector>

namespace cknn::planner {

double distance(const metric_weights& w, const pose& a, const pose& b) {
  const double dot = std::min(1.0, std::abs(a.orientation.coeffs().dot(b.orientation.coeffs())));
  return w.position * (a.position - b.position).norm() + w.rotation * std::acos(dot);
}

pose interpolate(const pose& a, const pose& b, double t) {
  pose p;
  p.position = a.position + t * (b.position - a.position);
  p.orientation = a.orientation.slerp(t, b.orientation).normalized();  // Eigen: the shorter arc
  return p;
}

namespace {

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
  robot_model_ = make_model(s.robot, "robot");
  environment_model_ = make_model(s.environment, "environment");
  environment_ = std::make_unique<fcl::CollisionObjectd>(environment_model_);
  environment_->computeAABB();
}

bool collision_checker::valid(context& ctx, const pose& p) const {
  if (!bounds_.contains(p.position)) return false;
  ++ctx.state_checks_;
  fcl::Transform3d tf = fcl::Transform3d::Identity();
  tf.linear() = p.orientation.toRotationMatrix();
  tf.translation() = p.position;
  ctx.robot_->setTransform(tf);
  fcl::CollisionRequestd request;  // first contact only
  fcl::CollisionResultd result;
  fcl::collide(ctx.robot_.get(), environment_.get(), request, result);
  return !result.isCollision();
}

bool collision_checker::motion_valid(context& ctx, const pose& a, const pose& b, double step) const {
  if (!(step > 0)) throw std::invalid_argument("cknn::planner::motion_valid: step must be positive");
  if (!valid(ctx, b)) return false;
  const double d = distance(weights_, a, b);
  const auto segments = static_cast<long>(std::ceil(d / step));
  for (long i = 1; i < segments; ++i)
    if (!valid(ctx, interpolate(a, b, double(i) / double(segments)))) return false;
  return true;
}

}  // namespace cknn::planner
