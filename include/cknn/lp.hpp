#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/lp.hpp -- R^N with a Minkowski metric: l1, l2, linf and lp<N, P> for any integer P >= 1.
//
// Keys are `Eigen::Matrix<Scalar, N, 1>`; N may be `Eigen::Dynamic`, in which case the dimension is
// given to the constructor (`l2<Eigen::Dynamic> s{7}` for a 7-joint arm). d(a, b) =
// (sum_i |a_i - b_i|^P)^(1/P), or max_i |a_i - b_i| for linf. A region is the axis-aligned box of
// the keys below a node; its bound is the same metric from the query to the nearest point of the
// box, which never exceeds the distance to any key in it. Split axes are the coordinates.
// Thread contract: every member is const after construction and safe from any thread.
//
//   cknn::l2<3> s;
//   Eigen::Vector3d a{0, 0, 0}, b{3, 4, 0};
//   s.distance(a, b);   // 5
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

#include "space.hpp"

namespace cknn {
namespace detail {

/// P value that stands for the maximum norm.
inline constexpr int p_infinity = 0;

/// The Minkowski metric with exponent P (p_infinity for L-infinity) on Scalar^N.
template <int N, int P, class Scalar>
class minkowski {
  static_assert(std::is_floating_point_v<Scalar>, "cknn: Scalar must be float or double");
  static_assert(N == Eigen::Dynamic || N >= 1,
                "cknn: the dimension must be >= 1 or Eigen::Dynamic");
  static_assert(P >= 0, "cknn: lp<N, P> needs an integer P >= 1");

 public:
  using scalar = Scalar;
  using distance_type = Scalar;
  using key_type = Eigen::Matrix<Scalar, N, 1>;
  static constexpr feature features =
      feature::distance_within | (P == 2 ? feature::distance_floor : feature::none);

  /// Fixed dimension.
  minkowski() requires(N != Eigen::Dynamic) = default;
  /// Run-time dimension (N == Eigen::Dynamic). Throws: std::invalid_argument if dim < 1.
  explicit minkowski(std::size_t dim) requires(N == Eigen::Dynamic) : dim_(dim) {
    if (dim < 1) throw std::invalid_argument("cknn::lp: the dimension must be at least 1");
  }

  /// The metric on keys. Keys are not validated (use it on keys you trust; the tree validates).
  distance_type distance(const key_type& a, const key_type& b) const {
    return unreduce(rdistance(a.data(), b.data()));
  }

  std::size_t dimension() const noexcept { return dim(); }
  static constexpr std::size_t region_point_size() noexcept requires(N != Eigen::Dynamic) {
    return static_cast<std::size_t>(N);
  }
  std::size_t region_point_size() const noexcept requires(N == Eigen::Dynamic) { return dim_; }

  /// Throws: std::invalid_argument for a key of the wrong size or with a NaN or infinite entry.
  void encode(const key_type& k, Scalar* out) const {
    if (static_cast<std::size_t>(k.size()) != dim())
      throw std::invalid_argument("cknn::lp: key has " + std::to_string(k.size()) +
                                  " coordinates, the space has " + std::to_string(dim()));
    for (std::size_t i = 0; i < dim(); ++i) {
      const Scalar x = k[static_cast<Eigen::Index>(i)];
      if (!std::isfinite(x))
        throw std::invalid_argument("cknn::lp: key coordinate " + std::to_string(i) + " is " +
                                    std::to_string(x) + " (not finite)");
      out[i] = x;
    }
  }
  void to_region_point(const Scalar* p, Scalar* out) const noexcept {
    std::copy(p, p + dim(), out);
  }

  Scalar rdistance(const Scalar* a, const Scalar* b) const noexcept {
    Scalar acc = 0;
    for (std::size_t i = 0; i < dim(); ++i) acc = accumulate(acc, std::abs(a[i] - b[i]));
    return acc;
  }
  /// For cartesian products: the distance, or +inf once it is known to exceed budget (L1, L2 and
  /// Linf compare in the reduced form first, so a far key costs no square root).
  Scalar distance_within(const Scalar* a, const Scalar* b, Scalar budget) const noexcept {
    const Scalar r = rdistance(a, b);
    if constexpr (P == 1 || P == 2 || P == p_infinity)
      if (r > reduce(budget)) return std::numeric_limits<Scalar>::infinity();
    return unreduce(r);
  }
  /// For cartesian products: a lower bound on the squared distance from products and sums only,
  /// up to its rounding (L2: the squared distance itself).
  Scalar distance_floor_sq(const Scalar* a, const Scalar* b) const noexcept requires(P == 2) {
    return rdistance(a, b);
  }
  static Scalar reduce(Scalar d) noexcept {
    if constexpr (P == 1 || P == p_infinity)
      return d;
    else if constexpr (P == 2)
      return d * d;
    else
      return std::pow(d, Scalar(P));
  }
  static Scalar unreduce(Scalar r) noexcept {
    if constexpr (P == 1 || P == p_infinity)
      return r;
    else if constexpr (P == 2)
      return std::sqrt(r);
    else
      return std::pow(r, Scalar(1) / Scalar(P));
  }

  // Region: the box of the keys below a node ([lo(i), hi(i)] on coordinate i).
  /// Reduced distance from q to the nearest point of the box; +inf for the empty box.
  template <region_view<Scalar> Region>
  Scalar region_rbound(Region r, const Scalar* q) const noexcept {
    Scalar acc = 0;
    for (std::size_t i = 0; i < dim(); ++i) {
      const Scalar gap = std::max(std::max(r.lo(i) - q[i], q[i] - r.hi(i)), Scalar(0));
      acc = accumulate(acc, gap);
    }
    return acc;
  }
  /// The coordinate of widest extent.
  template <region_view<Scalar> Region>
  split_candidate<Scalar> best_split(Region r) const noexcept {
    split_candidate<Scalar> best{0, -std::numeric_limits<Scalar>::infinity()};
    for (std::size_t i = 0; i < dim(); ++i) {
      const Scalar extent = r.hi(i) - r.lo(i);
      if (extent > best.extent) best = {i, extent};
    }
    return best;
  }

 private:
  std::size_t dim() const noexcept {
    if constexpr (N == Eigen::Dynamic)
      return dim_;
    else
      return static_cast<std::size_t>(N);
  }
  static Scalar accumulate(Scalar acc, Scalar gap) noexcept {
    if constexpr (P == 1)
      return acc + gap;
    else if constexpr (P == 2)
      return acc + gap * gap;
    else if constexpr (P == p_infinity)
      return std::max(acc, gap);
    else {
      Scalar power = gap;
      for (int i = 1; i < P; ++i) power *= gap;
      return acc + power;
    }
  }

  [[no_unique_address]] std::conditional_t<N == Eigen::Dynamic, std::size_t,
                                           std::integral_constant<std::size_t, 0>>
      dim_{};
};

}  // namespace detail

/// R^N with the L1 (Manhattan) metric.
template <int N, class Scalar = double>
struct l1 : detail::minkowski<N, 1, Scalar> {
  using detail::minkowski<N, 1, Scalar>::minkowski;
};
/// R^N with the Euclidean metric.
template <int N, class Scalar = double>
struct l2 : detail::minkowski<N, 2, Scalar> {
  using detail::minkowski<N, 2, Scalar>::minkowski;
};
/// R^N with the maximum (Chebyshev) metric.
template <int N, class Scalar = double>
struct linf : detail::minkowski<N, detail::p_infinity, Scalar> {
  using detail::minkowski<N, detail::p_infinity, Scalar>::minkowski;
};
/// R^N with the L^P metric, P an integer >= 1.
template <int N, int P, class Scalar = double>
struct lp : detail::minkowski<N, P, Scalar> {
  static_assert(P >= 1, "cknn: lp<N, P> needs P >= 1 (use linf for the maximum norm)");
  using detail::minkowski<N, P, Scalar>::minkowski;
};

}  // namespace cknn
