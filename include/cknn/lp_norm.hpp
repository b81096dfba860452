#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/lp_norm.hpp -- R^N with the L^p metric for an exponent p >= 1 chosen at run time.
//
// Use it where p is not known at compile time (scipy's cKDTree takes any p >= 1): keys, regions
// and splits are those of lp.hpp's spaces, the distance is (sum_i |a_i - b_i|^p)^(1/p), or
// max_i |a_i - b_i| for p = +inf. p = 1, 2 and +inf cost what l1, l2 and linf cost but for a
// branch on p; other p pay a pow per coordinate (lp<N, P> is faster for a fixed integer P).
// Thread contract: every member is const after construction and safe from any thread.
//
//   cknn::lp_norm<3> s{1.5};
//   s.distance({0, 0, 0}, {1, 1, 0});   // 2^(1/1.5)
#include <Eigen/Core>
#include <algorithm>
#include <cstddef>
#include <limits>

#include "detail/exponent.hpp"
#include "lp.hpp"
#include "space.hpp"

namespace cknn {

template <int N, class Scalar = double>
class lp_norm {
  using coordinates = detail::minkowski<N, 1, Scalar>;  // keys, region points and splits

 public:
  using scalar = Scalar;
  using distance_type = Scalar;
  using key_type = Eigen::Matrix<Scalar, N, 1>;
  static constexpr feature features = feature::distance_within;

  /// Fixed dimension, exponent p. Throws: std::invalid_argument unless p >= 1 (+inf allowed).
  explicit lp_norm(Scalar exponent) requires(N != Eigen::Dynamic) : exponent_(exponent) {}
  /// Run-time dimension. Throws: std::invalid_argument if dim < 1, or unless p >= 1.
  lp_norm(std::size_t dim, Scalar exponent) requires(N == Eigen::Dynamic)
      : coordinates_(dim), exponent_(exponent) {}

  Scalar p() const noexcept { return exponent_.p(); }
  /// The metric on keys. Keys are not validated (the tree validates).
  distance_type distance(const key_type& a, const key_type& b) const {
    return unreduce(rdistance(a.data(), b.data()));
  }

  std::size_t dimension() const noexcept { return coordinates_.dimension(); }
  static constexpr std::size_t region_point_size() noexcept requires(N != Eigen::Dynamic) {
    return static_cast<std::size_t>(N);
  }
  std::size_t region_point_size() const noexcept requires(N == Eigen::Dynamic) {
    return coordinates_.region_point_size();
  }
  /// Throws: std::invalid_argument for a key of the wrong size or with a NaN or infinite entry.
  void encode(const key_type& k, Scalar* out) const { coordinates_.encode(k, out); }
  void to_region_point(const Scalar* stored, Scalar* out) const noexcept {
    coordinates_.to_region_point(stored, out);
  }

  Scalar rdistance(const Scalar* a, const Scalar* b) const noexcept {
    Scalar acc = 0;
    for (std::size_t i = 0; i < dimension(); ++i)
      acc = exponent_.accumulate(acc, std::abs(a[i] - b[i]));
    return acc;
  }
  Scalar reduce(Scalar d) const noexcept { return exponent_.reduce(d); }
  Scalar unreduce(Scalar r) const noexcept { return exponent_.unreduce(r); }
  /// For cartesian products: the distance, or +inf once it exceeds budget.
  Scalar distance_within(const Scalar* a, const Scalar* b, Scalar budget) const noexcept {
    const Scalar d = unreduce(rdistance(a, b));
    return d > budget ? std::numeric_limits<Scalar>::infinity() : d;
  }

  /// Reduced distance from q to the nearest point of the box; +inf for the empty box.
  template <region_view<Scalar> Region>
  Scalar region_rbound(Region r, const Scalar* q) const noexcept {
    Scalar acc = 0;
    for (std::size_t i = 0; i < dimension(); ++i)
      acc =
          exponent_.accumulate(acc, std::max(std::max(r.lo(i) - q[i], q[i] - r.hi(i)), Scalar(0)));
    return acc;
  }
  template <region_view<Scalar> Region>
  split_candidate<Scalar> best_split(Region r) const noexcept {
    return coordinates_.best_split(r);
  }

 private:
  [[no_unique_address]] coordinates coordinates_{};
  detail::exponent<Scalar> exponent_;
};

}  // namespace cknn
