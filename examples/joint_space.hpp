#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// examples/joint_space.hpp -- a space that is not in the library: the joint space of a planar arm
// with N revolute joints, written against the space protocol of cknn/space.hpp.
//
// A configuration is N joint angles in radians (any finite values; stored wrapped to [-pi, pi]).
// The distance is the weighted Euclidean metric of the flat torus T^N:
//   d(a, b) = sqrt(sum_i (w_i * c(a_i, b_i))^2),  c = the shorter arc between two angles,
// so that joints nearer the base, which move more of the arm, can weigh more. It is a metric
// (the product of N circles with the L2 combination). A region is a box of stored angles; its
// bound is the same metric from the query to the box, each joint the shorter way round to the
// nearer end of its interval. docs/spaces.md walks through every member.
// Thread contract: every member is const after construction and safe from any thread.
//
//   arm::joint_space<3> s{{2.0, 1.0, 0.5}};
//   double d = s.distance({0, 0, 0}, {3.1, 0, 0});   // 2 * 3.1
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include <cknn/space.hpp>

namespace arm {

template <std::size_t N>
class joint_space {
 public:
  using scalar = double;
  using distance_type = double;
  using key_type = std::array<double, N>;  // joint angles, radians
  /// The one speed-up this space offers: a scan may stop summing once the cap is exceeded.
  static constexpr cknn::feature features = cknn::feature::capped_distance;

  /// Throws: std::invalid_argument unless every weight is positive and finite.
  explicit joint_space(std::array<double, N> weights = ones()) : w_(weights) {
    for (std::size_t i = 0; i < N; ++i)
      if (!(std::isfinite(w_[i]) && w_[i] > 0))
        throw std::invalid_argument("arm::joint_space: weight " + std::to_string(i) + " is " +
                                    std::to_string(w_[i]) + " (must be positive and finite)");
  }

  // ---- the metric (what linear needs) ----------------------------------------------------------
  double distance(const key_type& a, const key_type& b) const {
    key_type x, y;
    for (std::size_t i = 0; i < N; ++i) x[i] = wrap(a[i]), y[i] = wrap(b[i]);
    return unreduce(rdistance(x.data(), y.data()));
  }
  static constexpr std::size_t dimension() noexcept { return N; }
  /// Stores the wrapped angles. Throws: std::invalid_argument for a NaN or infinite angle.
  static void encode(const key_type& k, double* out) {
    for (std::size_t i = 0; i < N; ++i) {
      if (!std::isfinite(k[i]))
        throw std::invalid_argument("arm::joint_space: joint " + std::to_string(i) + " is " +
                                    std::to_string(k[i]) + " (not finite)");
      out[i] = wrap(k[i]);
    }
  }
  /// The squared distance of stored keys: monotone in the distance, and no square root.
  double rdistance(const double* a, const double* b) const noexcept {
    return rdistance_capped(a, b, std::numeric_limits<double>::infinity());
  }
  /// rdistance, or a value above cap as soon as the partial sum exceeds it.
  double rdistance_capped(const double* a, const double* b, double cap) const noexcept {
    double acc = 0;
    for (std::size_t i = 0; i < N && acc <= cap; ++i) {
      const double g = w_[i] * arc(std::abs(a[i] - b[i]));
      acc += g * g;
    }
    return acc;
  }
  static double reduce(double d) noexcept { return d * d; }
  static double unreduce(double r) noexcept { return std::sqrt(r); }

  // ---- what a kd-tree adds: region points, bounds and splits ----------------------------------
  /// The region point is the stored form itself: axis i splits joint i.
  static constexpr std::size_t region_point_size() noexcept { return N; }
  static void to_region_point(const double* p, double* out) noexcept { std::copy(p, p + N, out); }
  /// Squared lower bound from stored key q to the box [lo, hi] of a region: per joint 0 inside
  /// its interval, else the shorter way round to the nearer end; +inf for an empty region.
  template <cknn::region_view<double> Region>
  double region_rbound(Region r, const double* q) const noexcept {
    double acc = 0;
    for (std::size_t i = 0; i < N; ++i) {
      const double lo = r.lo(i), hi = r.hi(i), x = q[i];
      if (lo > hi) return std::numeric_limits<double>::infinity();  // no key yet
      double gap = 0;
      if (x > hi)
        gap = std::min(x - hi, two_pi - (x - lo));
      else if (x < lo)
        gap = std::min(lo - x, two_pi - (hi - x));
      gap *= w_[i];
      acc += gap * gap;
    }
    return acc;
  }
  /// The joint whose interval, weighted, is widest.
  template <cknn::region_view<double> Region>
  cknn::split_candidate<double> best_split(Region r) const noexcept {
    cknn::split_candidate<double> best{0, -std::numeric_limits<double>::infinity()};
    for (std::size_t i = 0; i < N; ++i) {
      const double extent = w_[i] * (r.hi(i) - r.lo(i));
      if (extent > best.extent) best = {i, extent};
    }
    return best;
  }

 private:
  static constexpr double pi = std::numbers::pi;
  static constexpr double two_pi = 2 * std::numbers::pi;
  static std::array<double, N> ones() noexcept {
    std::array<double, N> w;
    w.fill(1.0);
    return w;
  }
  /// An angle reduced to [-pi, pi].
  static double wrap(double a) noexcept { return std::remainder(a, two_pi); }
  /// The shorter arc for a difference d in [0, 2 pi] of stored angles.
  static double arc(double d) noexcept { return d > pi ? two_pi - d : d; }

  std::array<double, N> w_;
};

static_assert(cknn::space<joint_space<3>>);

}  // namespace arm
