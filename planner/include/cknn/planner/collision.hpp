#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/planner/collision.hpp -- FCL collision checking of a rigid robot against a static scene.
//
// Both meshes become `fcl::BVHModel<fcl::OBBRSSd>` once (with FCL 0.7 other bounding-volume
// types copy both models on every collide()). The checker is immutable after construction and
// shared by all threads; each thread makes its own `context`, which holds the thread's robot
// collision object (its pose changes with every check) and its counters. A state is valid when its
// position lies in the scene's bounds and the robot placed there does not touch the environment.
// A motion is checked by interpolating position linearly and rotation by slerp at a fixed
// resolution, measured in the planner's metric d = w_p |dp| + w_r acos|q1.q2|; by default the
// resolution is 1% of the metric's extent (bounds diagonal * w_p + pi/2 * w_r), OMPL's default.
// Thread contract: all members of collision_checker are const and safe from any thread; a context
// is used by one thread at a time.
//
//   cknn::planner::collision_checker checker{scene, {1.0, 100.0}};
//   auto ctx = checker.make_context();
//   bool ok = checker.motion_valid(ctx, a, b);
#include <fcl/geometry/bvh/BVH_model.h>
#include <fcl/math/bv/OBBRSS.h>
#include <fcl/narrowphase/collision_object.h>

#include <cstdint>
#include <memory>

#include "cknn/planner/scene.hpp"

namespace cknn::planner {

/// Weights of the SE(3) metric d = position * |dp| + rotation * acos|q1.q2|.
struct metric_weights {
  double position = 1.0;
  double rotation = 100.0;
};

/// The planner's SE(3) distance, cknn::se3's formula with these weights.
double distance(const metric_weights& w, const pose& a, const pose& b);
/// The pose a fraction t in [0, 1] of the way from a to b: lerp of position, slerp of rotation.
pose interpolate(const pose& a, const pose& b, double t);

class collision_checker {
 public:
  /// One thread's robot object and counters.
  class context {
   public:
    std::uint64_t state_checks() const noexcept { return state_checks_; }
    std::uint64_t distance_queries() const noexcept { return distance_queries_; }
    /// Interior poses that known clearances cleared without a state check.
    std::uint64_t cleared_poses() const noexcept { return cleared_poses_; }

   private:
    friend class collision_checker;
    explicit context(std::shared_ptr<fcl::CollisionGeometryd> robot);
    std::unique_ptr<fcl::CollisionObjectd> robot_;
    std::uint64_t state_checks_ = 0;
    std::uint64_t distance_queries_ = 0;
    std::uint64_t cleared_poses_ = 0;
  };

  /// resolution_fraction: the motion-check step as a fraction of the metric's extent.
  /// Throws: std::invalid_argument if the scene has an empty mesh or the fraction is not in (0, 1].
  collision_checker(const scene& s, metric_weights w, double resolution_fraction = 0.01);

  context make_context() const { return context(robot_model_); }

  /// Whether the robot at p lies in bounds and touches nothing.
  bool valid(context& ctx, const pose& p) const;
  /// Whether every pose on the motion from a to b, sampled at the planning resolution, is valid;
  /// a is assumed valid (OMPL's convention), b is checked first, then the interior poses as in
  /// interior_valid.
  bool motion_valid(context& ctx, const pose& a, const pose& b) const {
    return motion_valid(ctx, a, b, resolution_);
  }
  /// The same at a given step length (in metric units), e.g. finer to re-verify a path.
  bool motion_valid(context& ctx, const pose& a, const pose& b, double step) const;
  /// motion_valid for a motion whose two ends are both known to be valid: only the ceil(d / step)
  /// - 1 interior poses are checked, coarse to fine (the midpoint first, then the quarter points,
  /// and so on, as OMPL's DiscreteMotionValidator bisects), so that a blocked motion is usually
  /// rejected after a few checks. The answer is motion_valid's; only the order of the checks
  /// differs from a sweep.
  bool interior_valid(context& ctx, const pose& a, const pose& b) const {
    return interior_valid(ctx, a, b, resolution_);
  }
  bool interior_valid(context& ctx, const pose& a, const pose& b, double step) const;
  /// interior_valid where lower bounds on the ends' clearances are known (as clearance()
  /// returns; 0 for an end whose clearance is not known): no robot point moves more than t S
  /// over the first t of the motion (S as in motion_certified), so a pose at t with t S <
  /// clearance_a, or (1 - t) S < clearance_b, keeps the robot off the environment and is not
  /// checked. The answer is interior_valid's; only fewer poses are checked.
  bool interior_valid_cleared(context& ctx, const pose& a, const pose& b, double clearance_a,
                              double clearance_b) const;
  /// motion_valid from an end a whose clearance is known: b is checked first, then the interior
  /// poses that clearance_a does not clear. The answer is motion_valid's.
  bool motion_valid_cleared(context& ctx, const pose& a, const pose& b, double clearance_a) const;

  /// A lower bound on the distance between the robot at p and the environment, at least 0.8 of it
  /// (an approximate FCL distance query; 0 when touching).
  double clearance(context& ctx, const pose& p) const;
  /// Whether the whole continuous motion from a to b keeps at least min_clearance() from the
  /// environment, by conservative advancement: with clearance c at a pose, no robot point can
  /// touch anything within the next c / S of the motion parameter, where S = |p_b - p_a| +
  /// robot_radius * (rotation angle between a and b) bounds how far any robot point travels along
  /// the lerp/slerp path (per unit of t). Unlike motion_valid, no contact between samples can be
  /// missed.
  bool motion_certified(context& ctx, const pose& a, const pose& b) const {
    return motion_certified(ctx, a, b, clearance(ctx, a), clearance(ctx, b));
  }
  /// The same with the clearances of a and b already known. It bisects: the piece [t0, t1] is
  /// certified when c(t0) + c(t1) >= (t1 - t0) S, else its midpoint is measured (and must keep
  /// min_clearance) and both halves are tried.
  bool motion_certified(context& ctx, const pose& a, const pose& b, double clearance_a,
                        double clearance_b) const;
  /// motion_certified with the floor lowered as far as the motion needs: tried at min_clearance(),
  /// then at floors 8x lower each, down to 1e-6 of the bounds' diagonal. Returns the floor that
  /// certified the motion, or 0 when none did (a contact, or no floor low enough). A motion that
  /// passes the sampled check is thus rejected only when it comes closer than that lowest floor.
  double certified_floor(context& ctx, const pose& a, const pose& b) const;
  /// Motions closer than this to the environment are rejected by motion_certified: 1e-3 of the
  /// bounds' diagonal, or half the clearance of the scene's start or goal where that is less (so
  /// that a start or goal close to the environment can still be left or reached).
  double min_clearance() const noexcept { return min_clearance_; }
  /// Largest distance from the robot's reference point to one of its vertices.
  double robot_radius() const noexcept { return robot_radius_; }

  double resolution() const noexcept { return resolution_; }
  double extent() const noexcept { return extent_; }
  const metric_weights& weights() const noexcept { return weights_; }
  const Eigen::AlignedBox3d& bounds() const noexcept { return bounds_; }

 private:
  metric_weights weights_;
  Eigen::AlignedBox3d bounds_;
  double extent_, resolution_, min_clearance_, lowest_floor_, robot_radius_ = 0;
  std::shared_ptr<fcl::CollisionGeometryd> robot_model_;
  std::shared_ptr<fcl::CollisionGeometryd> environment_model_;
  std::unique_ptr<fcl::CollisionObjectd> environment_;  // identity pose; read only

  enum class certification { certified, contact, too_close };
  /// motion_certified at a given floor, telling a contact (a clearance of 0) from a floor breach.
  certification certify(context& ctx, const pose& a, const pose& b, double clearance_a,
                        double clearance_b, double floor) const;
  /// How far, at most, any robot point travels along the motion from a to b, per unit of t.
  double sweep(const pose& a, const pose& b) const;
  /// The interior poses of the motion at step, coarse to fine, except those skip(t) clears.
  template <class Skip>
  bool interior_valid_except(context& ctx, const pose& a, const pose& b, double step,
                             Skip skip) const;
};

}  // namespace cknn::planner
