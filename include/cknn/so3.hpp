#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/so3.hpp -- SO(3), 3-D rotations as unit quaternions, q and -q the same rotation.
//
// The key is `Eigen::Quaternion<Scalar>`. Mind the order: Eigen's constructor takes (w, x, y, z)
// and stores (x, y, z, w); `coeffs()` is (x, y, z, w), and so is the stored form here. The metric
// is the paper's d(a, b) = acos|a . b|, half the angle of the relative rotation, in [0, pi/2]:
// acos itself where it is well conditioned (|a . b| <= 7/8), else the stable form
// 2 asin(|a - s b| / 2) with s = sign(a . b), so d(q, q) = d(q, -q) = 0 exactly, orthogonal
// quaternions are exactly pi/2 apart and no distance exceeds pi/2. Queries reject far keys from
// the chord |a - s b| (a lower bound on d) before any inverse trigonometric function, and bound
// regions with polynomials below asin and below each half-space's normal factor (one square
// root per bound, no division). A key whose norm is off 1 by more than `norm_tolerance`
// is rejected; one within it is normalised before it is stored.
//
// Partitioning (docs/design.md, "SO(3)"): the first split of an SO(3) axis is the *volume* split
// into four children, volume v holding the rotations whose largest-magnitude component is v (first
// such on ties), represented with q_v > 0. Inside volume v, axis j != v has coordinate
// t_j = q_j / q_v in [-1, 1] (monotone in the angle theta_j = atan(t_j) of the paper); a region
// is {lo_j <= t_j <= hi_j}, the intersection of half-spaces p . a >= 0 with a in {n(lo_j),
// -n(hi_j), e_v}, n(t) = (e_j - t e_v) / sqrt(1 + t^2). The bound from a unit x is the largest
// geodesic distance asin(-x . a) from x to a violated half-space; both x = q and x = -q are tried
// and the smaller kept, because the nearer representative of a rotation may be -p.
// Thread contract: every member is const and safe from any thread.
//
//   cknn::so3<> s;
//   Eigen::Quaterniond a = Eigen::Quaterniond::Identity();
//   s.distance(a, Eigen::Quaterniond(-1, 0, 0, 0));   // 0: the same rotation
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

#include "space.hpp"

namespace cknn {

template <class Scalar = double>
struct so3 {
  static_assert(std::is_floating_point_v<Scalar>, "cknn: Scalar must be float or double");
  using scalar = Scalar;
  using distance_type = Scalar;
  using key_type = Eigen::Quaternion<Scalar>;
  static constexpr std::size_t context_size = 1;
  static constexpr feature features = feature::volumes | feature::capped_distance |
                                      feature::distance_within | feature::distance_floor;
  /// Largest accepted | |q| - 1 |: 1e-6 for double, 1e-4 for float.
  static constexpr Scalar norm_tolerance =
      std::is_same_v<Scalar, float> ? Scalar(1e-4) : Scalar(1e-6);

  /// acos|a . b| in [0, pi/2]: from acos where that is well conditioned (|a . b| <= 7/8, angles
  /// above 0.5), else from the chord, 2 asin(|a - s b| / 2), which keeps full precision down to
  /// the smallest angles; d(q, q) = d(q, -q) = 0 exactly and orthogonal quaternions give pi/2.
  distance_type distance(const key_type& a, const key_type& b) const noexcept {
    return rdistance(a.coeffs().data(), b.coeffs().data());
  }

  static constexpr std::size_t dimension() noexcept { return 4; }
  /// Region point: the three coordinates t_j of the axes j = v + 1, v + 2, v + 3 (mod 4), which
  /// axes 0..2 split binary and the box bounds, and v, the key's volume (axis 3, the volume
  /// split). Inside a volume every key has the same v, so the coordinates mean the same axes.
  static constexpr std::size_t region_point_size() noexcept { return 4; }
  static constexpr std::size_t box_size() noexcept { return 3; }

  /// Throws: std::invalid_argument for a non-finite component or a norm off 1 by more than
  /// norm_tolerance.
  static void encode(const key_type& q, Scalar* out) {
    const auto& c = q.coeffs();
    for (int i = 0; i < 4; ++i)
      if (!std::isfinite(c[i]))
        throw std::invalid_argument("cknn::so3: quaternion component " + std::to_string(i) +
                                    " is " + std::to_string(c[i]) + " (not finite)");
    const Scalar norm = c.norm();
    if (!(std::abs(norm - 1) <= norm_tolerance))
      throw std::invalid_argument("cknn::so3: quaternion norm " + std::to_string(norm) +
                                  " is off 1 by more than the tolerance " +
                                  std::to_string(norm_tolerance));
    for (int i = 0; i < 4; ++i) out[i] = c[i] / norm;
  }
  static void to_region_point(const Scalar* p, Scalar* out) noexcept {
    const int v = volume_of(p);
    for (int a = 0; a < 3; ++a) out[a] = p[(v + 1 + a) & 3] / p[v];
    out[3] = Scalar(v);
  }
  /// The volume of a stored quaternion: index of its first largest-magnitude component.
  static int volume_of(const Scalar* p) noexcept {
    int v = 0;
    for (int j = 1; j < 4; ++j)
      if (std::abs(p[j]) > std::abs(p[v])) v = j;
    return v;
  }

  /// The distance of stored keys (see distance); the reduced form is the distance itself.
  static Scalar rdistance(const Scalar* a, const Scalar* b) noexcept {
    return rdistance_capped(a, b, std::numeric_limits<Scalar>::infinity());
  }
  /// rdistance, or +inf once the distance is known to exceed cap. The chord |a - s b| (s the sign
  /// of a . b) never exceeds the angle 2 asin(chord / 2), so a key whose chord is beyond the cap
  /// is rejected from four differences, with no square root and no asin.
  static Scalar rdistance_capped(const Scalar* a, const Scalar* b, Scalar cap) noexcept {
    const Scalar dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
    const Scalar s = dot < 0 ? Scalar(-1) : Scalar(1);
    Scalar chord2 = 0;
    for (int i = 0; i < 4; ++i) {
      const Scalar e = a[i] - s * b[i];
      chord2 += e * e;
    }
    // Widened by a few ulps: rounding must never reject a key that lies within the cap.
    if (chord2 > cap * cap * (1 + 16 * std::numeric_limits<Scalar>::epsilon()))
      return std::numeric_limits<Scalar>::infinity();
    if (s * dot <= acos_switch) return std::min(std::acos(s * dot), half_pi);
    return 2 * std::asin(std::min(Scalar(1), std::sqrt(chord2) / 2));
  }
  /// For cartesian products, which add true distances: the same as rdistance_capped.
  static Scalar distance_within(const Scalar* a, const Scalar* b, Scalar budget) noexcept {
    return rdistance_capped(a, b, budget);
  }
  /// For cartesian products: a lower bound on the squared distance with no square root, no
  /// inverse trigonometric function and no branch: the squared chord 2 - 2|a . b| (the chord
  /// 2 sin(d / 2) never exceeds d), less what the dot product's rounding and the stored keys'
  /// norms (1 within a few ulps) can add to it.
  static Scalar distance_floor_sq(const Scalar* a, const Scalar* b) noexcept {
    const Scalar dot = a[0] * b[0] + a[1] * b[1] + a[2] * b[2] + a[3] * b[3];
    return 2 * (1 - std::abs(dot)) - floor_slack;
  }
  static Scalar reduce(Scalar d) noexcept { return d; }
  static Scalar unreduce(Scalar r) noexcept { return r; }

  // Volumes (feature::volumes): axis 3 is the volume split, its coordinate the key's volume;
  // a region's context byte is the volume it lies in, or no_volume above the volume split.
  static void clear_context(std::int8_t* ctx) noexcept { ctx[0] = no_volume; }
  static constexpr bool is_volume_axis(std::size_t axis) noexcept { return axis == volume_axis; }
  static void enter_volume(std::int8_t* ctx, std::size_t, int v) noexcept {
    ctx[0] = static_cast<std::int8_t>(v);
  }

  /// Lower bound on the distance from stored key x to any key in the region: asin of the
  /// largest half-space violation, through polynomials that stay below the normal factors and
  /// below asin (one square root, no division, no asin). 0 outside a volume.
  template <region_view<Scalar> Region>
  static Scalar region_rbound(Region r, const Scalar* x) noexcept {
    const Scalar s = violation(r, x);
    return s > 1 ? s : asin_below(s);  // +inf: an empty region
  }
  /// Outside a volume: the volume split, extent pi/2 (the diameter of SO(3)). Inside volume v:
  /// the axis j != v whose angle range atan(hi_j) - atan(lo_j) is widest, the first in j's order
  /// on a tie.
  template <region_view<Scalar> Region>
  static split_candidate<Scalar> best_split(Region r) noexcept {
    const int v = r.context()[0];
    if (v == no_volume) return {volume_axis, std::numbers::pi_v<Scalar> / 2};
    split_candidate<Scalar> best{0, -std::numeric_limits<Scalar>::infinity()};
    for (int j = 0; j < 4; ++j) {
      if (j == v) continue;
      const auto a = static_cast<std::size_t>((j - v - 1) & 3);  // j's coordinate in the point
      const Scalar extent = std::atan(r.hi(a)) - std::atan(r.lo(a));
      if (extent > best.extent) best = {a, extent};
    }
    return best;
  }

 private:
  /// A value in [0, 1] no larger than sin theta, theta the geodesic distance from x (or -x, the
  /// same rotation) to the region: the largest violation of any of its half-spaces, less the
  /// rounding it may carry. +inf for an empty region.
  template <class Region>
  static Scalar violation(Region r, const Scalar* x) noexcept {
    const int v = r.context()[0];
    if (v == no_volume) return 0;
    // Largest violation of any half-space, for x (sq) and for -x (snq).
    Scalar sq = std::max(-x[v], Scalar(0));  // half-space p_v >= 0
    Scalar snq = std::max(x[v], Scalar(0));
    for (int t = 1; t < 4; ++t) {
      const int j = (v + t) & 3;  // the axes other than v, without a branch on v
      const Scalar lo = r.lo(static_cast<std::size_t>(t - 1));
      const Scalar hi = r.hi(static_cast<std::size_t>(t - 1));
      if (!(lo <= hi)) return std::numeric_limits<Scalar>::infinity();  // empty
      // x . n(lo) and x . -n(hi), each scaled by a little less than its true norm factor, which
      // shrinks the positive (violated) ones, the only ones the maximum can take.
      const Scalar a_lo = (x[j] - lo * x[v]) * inverse_norm_below(lo);  // x . n(lo)
      const Scalar a_hi = (hi * x[v] - x[j]) * inverse_norm_below(hi);  // x . -n(hi)
      sq = std::max(sq, std::max(-a_lo, -a_hi));
      snq = std::max(snq, std::max(a_lo, a_hi));
    }
    // Rounding slack: s may be computed a few ulps high; a lower bound must never be.
    return std::clamp(std::min(sq, snq) - slack, Scalar(0), Scalar(1));
  }
  /// A positive lower bound on 1 / sqrt(1 + t^2) for |t| <= 1 (every cell of a region inside a
  /// volume: |q_j| <= |q_v|), at most 1.6e-4 below it, with no square root or division: a
  /// degree-4 fit in t^2 (|error| <= 7.3e-5 checked on a 10^-8 grid of [0, 1]) less 8e-5, which
  /// also covers its rounding in float.
  static Scalar inverse_norm_below(Scalar t) noexcept {
    const Scalar s = t * t;
    return Scalar(0.9999270397 - 8e-5) +
           s * (Scalar(-0.4960402995) +
                s * (Scalar(0.3389851288) +
                     s * (Scalar(-0.1866426739) + s * Scalar(0.0509307025))));
  }
  /// A lower bound on asin s for s in [0, 1]: the handbook form pi/2 - sqrt(1 - s) P(s) (P of
  /// degree 7, Abramowitz & Stegun 4.4.46, |error| <= 2.2e-8 checked on a 10^-8 grid of [0, 1])
  /// less its error and its own rounding.
  static Scalar asin_below(Scalar s) noexcept {
    const Scalar p =
        Scalar(1.5707963050) +
        s * (Scalar(-0.2145988016) +
             s * (Scalar(0.0889789874) +
                  s * (Scalar(-0.0501743046) +
                       s * (Scalar(0.0308918810) +
                            s * (Scalar(-0.0170881256) +
                                 s * (Scalar(0.0066700901) + s * Scalar(-0.0012624911)))))));
    return std::max(Scalar(0), half_pi - std::sqrt(1 - s) * p - asin_margin);
  }
  static constexpr std::int8_t no_volume = -1;
  static constexpr std::size_t volume_axis = 3;
  static constexpr Scalar half_pi = std::numbers::pi_v<Scalar> / 2;
  /// Where distance switches from the chord form to acos: |a . b| = 7/8, an angle of 0.505.
  static constexpr Scalar acos_switch = Scalar(0.875);
  /// Rounding a violation may carry (its inputs are unit vectors and t values in [-1, 1]).
  static constexpr Scalar slack = 64 * std::numeric_limits<Scalar>::epsilon();
  /// What rounding may add to distance_floor_sq: 4 ulps from the dot product, 8 from the norms.
  static constexpr Scalar floor_slack = 32 * std::numeric_limits<Scalar>::epsilon();
  /// asin_below's polynomial error plus the rounding of its evaluation.
  static constexpr Scalar asin_margin = Scalar(4e-8) + 64 * std::numeric_limits<Scalar>::epsilon();
};

}  // namespace cknn
