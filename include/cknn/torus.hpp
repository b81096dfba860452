#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/torus.hpp -- a periodic box: R^N modulo the periods L_i, with the L^p metric.
//
// For points in a periodic box (molecular simulation, scipy's cKDTree `boxsize`): coordinate i
// wraps with period L_i > 0, and the distance is the L^p combination (any p >= 1, or +inf) of the
// per-axis gaps min(|a_i - b_i|, L_i - |a_i - b_i|) of the wrapped coordinates. Keys are
// `Eigen::Matrix<Scalar, N, 1>` of any finite values; a key is stored wrapped into [0, L_i). A
// region is the box of stored coordinates below a node; its bound takes, per axis, the shorter
// way round from the query to the nearer end of the region's interval, which never exceeds the
// gap to any key inside it. Split axes are the coordinates.
// Thread contract: every member is const after construction and safe from any thread.
//
//   cknn::torus<2> box{Eigen::Vector2d{10, 10}, 2.0};   // a 10 x 10 box, Euclidean
//   box.distance({0.5, 5}, {9.5, 5});                    // 1: across the wrap
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <stdexcept>
#include <string>

#include "detail/exponent.hpp"
#include "space.hpp"

namespace cknn {

template <int N, class Scalar = double>
class torus {
  static_assert(std::is_floating_point_v<Scalar>, "cknn: Scalar must be float or double");
  static_assert(N == Eigen::Dynamic || N >= 1,
                "cknn: the dimension must be >= 1 or Eigen::Dynamic");

 public:
  using scalar = Scalar;
  using distance_type = Scalar;
  using key_type = Eigen::Matrix<Scalar, N, 1>;

  /// Periods (their size is the dimension) and the exponent p (default 2, Euclidean).
  /// Throws: std::invalid_argument unless every period is positive and finite and p >= 1.
  explicit torus(key_type periods, Scalar exponent = 2)
      : periods_(std::move(periods)), exponent_(exponent) {
    if (periods_.size() < 1) throw std::invalid_argument("cknn::torus: no periods");
    for (Eigen::Index i = 0; i < periods_.size(); ++i)
      if (!(std::isfinite(periods_[i]) && periods_[i] > 0))
        throw std::invalid_argument("cknn::torus: period " + std::to_string(i) + " is " +
                                    std::to_string(periods_[i]) + " (must be positive and finite)");
  }

  const key_type& periods() const noexcept { return periods_; }
  Scalar p() const noexcept { return exponent_.p(); }
  /// The metric on keys, wrapped first. Keys are not validated (the tree validates).
  distance_type distance(const key_type& a, const key_type& b) const {
    key_type x(periods_.size()), y(periods_.size());
    for (Eigen::Index i = 0; i < periods_.size(); ++i)
      x[i] = wrap(a[i], periods_[i]), y[i] = wrap(b[i], periods_[i]);
    return unreduce(rdistance(x.data(), y.data()));
  }

  std::size_t dimension() const noexcept { return static_cast<std::size_t>(periods_.size()); }
  static constexpr std::size_t region_point_size() noexcept requires(N != Eigen::Dynamic) {
    return static_cast<std::size_t>(N);
  }
  std::size_t region_point_size() const noexcept requires(N == Eigen::Dynamic) {
    return dimension();
  }
  /// Stores the key wrapped into [0, L_i). Throws: std::invalid_argument for a key of the wrong
  /// size or with a NaN or infinite entry.
  void encode(const key_type& k, Scalar* out) const {
    if (k.size() != periods_.size())
      throw std::invalid_argument("cknn::torus: key has " + std::to_string(k.size()) +
                                  " coordinates, the space has " + std::to_string(periods_.size()));
    for (Eigen::Index i = 0; i < k.size(); ++i) {
      if (!std::isfinite(k[i]))
        throw std::invalid_argument("cknn::torus: key coordinate " + std::to_string(i) + " is " +
                                    std::to_string(k[i]) + " (not finite)");
      out[i] = wrap(k[i], periods_[i]);
    }
  }
  void to_region_point(const Scalar* stored, Scalar* out) const noexcept {
    std::copy(stored, stored + dimension(), out);
  }

  Scalar rdistance(const Scalar* a, const Scalar* b) const noexcept {
    Scalar acc = 0;
    for (std::size_t i = 0; i < dimension(); ++i) {
      const Scalar d = std::abs(a[i] - b[i]), l = periods_[static_cast<Eigen::Index>(i)];
      acc = exponent_.accumulate(acc, std::min(d, l - d));
    }
    return acc;
  }
  Scalar reduce(Scalar d) const noexcept { return exponent_.reduce(d); }
  Scalar unreduce(Scalar r) const noexcept { return exponent_.unreduce(r); }

  /// Reduced lower bound from stored key q to the box of a region: per axis 0 inside the
  /// interval, else the shorter way round to its nearer end; +inf for the empty box.
  template <region_view<Scalar> Region>
  Scalar region_rbound(Region r, const Scalar* q) const noexcept {
    Scalar acc = 0;
    for (std::size_t i = 0; i < dimension(); ++i) {
      const Scalar lo = r.lo(i), hi = r.hi(i), x = q[i], l = periods_[static_cast<Eigen::Index>(i)];
      if (lo > hi) return std::numeric_limits<Scalar>::infinity();  // no key yet
      Scalar gap = 0;
      // The gaps to the interval's ends, rounded exactly as rdistance rounds a key's gap: the
      // one a key inside the interval has is never smaller.
      if (x > hi)
        gap = std::min(x - hi, l - (x - lo));
      else if (x < lo)
        gap = std::min(lo - x, l - (hi - x));
      acc = exponent_.accumulate(acc, std::max(gap, Scalar(0)));
    }
    return acc;
  }
  /// The coordinate whose interval is widest.
  template <region_view<Scalar> Region>
  split_candidate<Scalar> best_split(Region r) const noexcept {
    split_candidate<Scalar> best{0, -std::numeric_limits<Scalar>::infinity()};
    for (std::size_t i = 0; i < dimension(); ++i) {
      const Scalar extent = r.hi(i) - r.lo(i);
      if (extent > best.extent) best = {i, extent};
    }
    return best;
  }

 private:
  /// x wrapped into [0, l): the remainder of floor division, clamped below l against rounding.
  static Scalar wrap(Scalar x, Scalar l) noexcept {
    Scalar w = x - l * std::floor(x / l);
    if (!(w < l)) w = 0;  // x a tiny negative number, or x / l rounded up to the next integer
    return std::max(w, Scalar(0));
  }

  key_type periods_;
  detail::exponent<Scalar> exponent_;
};

}  // namespace cknn
