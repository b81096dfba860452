#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/so2.hpp -- SO(2), planar rotations as angles in radians, with wrap-around.
//
// The key is a Scalar angle (any finite value; it is stored reduced to [-pi, pi]). d(a, b) is the
// length of the shorter arc between them, in [0, pi]. A region is the interval [lo, hi] of stored
// angles below a node (an arc that never crosses the cut at +-pi); its bound is the shorter way
// round from the query to the nearer end of the arc, 0 inside it. The one split axis is the stored
// angle. Use it alone or as a component of `cartesian` (`se2` = R^2 x SO(2)).
// Thread contract: every member is const and safe from any thread.
//
//   cknn::so2<> s;
//   s.distance(3.0, -3.0);   // 2 pi - 6 = 0.283...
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
struct so2 {
  static_assert(std::is_floating_point_v<Scalar>, "cknn: Scalar must be float or double");
  using scalar = Scalar;
  using distance_type = Scalar;
  using key_type = Scalar;

  distance_type distance(key_type a, key_type b) const noexcept {
    const Scalar x = wrap(a), y = wrap(b);
    return rdistance(&x, &y);
  }

  static constexpr std::size_t dimension() noexcept { return 1; }
  static constexpr std::size_t region_point_size() noexcept { return 1; }

  /// Throws: std::invalid_argument for a NaN or infinite angle.
  static void encode(key_type angle, Scalar* out) {
    if (!std::isfinite(angle))
      throw std::invalid_argument("cknn::so2: angle " + std::to_string(angle) + " is not finite");
    out[0] = wrap(angle);
  }
  static void to_region_point(const Scalar* p, Scalar* out) noexcept { out[0] = p[0]; }

  static Scalar rdistance(const Scalar* a, const Scalar* b) noexcept {
    const Scalar d = std::abs(a[0] - b[0]);
    return d > pi ? two_pi - d : d;
  }
  static Scalar reduce(Scalar d) noexcept { return d; }
  static Scalar unreduce(Scalar r) noexcept { return r; }

  /// Distance from q to the arc [lo(0), hi(0)] of a region: 0 inside, else the shorter way
  /// round to an end; +inf for the empty region.
  template <region_view<Scalar> Region>
  static Scalar region_rbound(Region r, const Scalar* q) noexcept {
    const Scalar lo = r.lo(0), hi = r.hi(0);
    if (lo > hi) return std::numeric_limits<Scalar>::infinity();  // empty
    const Scalar x = q[0];
    if (x > hi) return std::min(x - hi, two_pi - (x - lo));
    if (x < lo) return std::min(lo - x, two_pi - (hi - x));
    return 0;
  }
  template <region_view<Scalar> Region>
  static split_candidate<Scalar> best_split(Region r) noexcept {
    return {0, r.hi(0) - r.lo(0)};
  }

 private:
  static constexpr Scalar pi = std::numbers::pi_v<Scalar>;
  static constexpr Scalar two_pi = 2 * std::numbers::pi_v<Scalar>;
  /// The angle reduced to [-pi, pi].
  static Scalar wrap(Scalar a) noexcept { return std::remainder(a, two_pi); }
};

}  // namespace cknn
