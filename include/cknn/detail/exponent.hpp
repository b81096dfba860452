#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/exponent.hpp -- the exponent p of an L^p metric chosen at run time.
//
// An L^p distance is (sum_i g_i^p)^(1/p) for p >= 1, or max_i g_i for p = +inf; its reduced form
// (cknn/space.hpp) is the sum of powers (the maximum for +inf), which is monotone in the distance
// and needs no root. p = 1, 2 and +inf take their own branches (no pow); any other p uses pow.
// Thread contract: immutable after construction; every member is safe from any thread.
//
//   detail::exponent<double> e{3.0};
//   double r = e.accumulate(e.accumulate(0, 1.0), 2.0);   // 1 + 8
//   double d = e.unreduce(r);                              // 9^(1/3)
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

namespace cknn::detail {

template <class Scalar>
class exponent {
 public:
  /// Throws: std::invalid_argument unless p >= 1 (+inf allowed; NaN is not).
  explicit exponent(Scalar p) : p_(p) {
    if (!(p >= 1))
      throw std::invalid_argument("cknn: the exponent p is " + std::to_string(p) +
                                  " (must be >= 1, or +inf)");
    kind_ = p == 1          ? kind::one
            : p == 2        ? kind::two
            : std::isinf(p) ? kind::infinity
                            : kind::general;
    inverse_ = kind_ == kind::infinity ? Scalar(0) : 1 / p;
  }
  Scalar p() const noexcept { return p_; }
  /// The reduced form after adding a coordinate whose gap is g >= 0.
  Scalar accumulate(Scalar acc, Scalar g) const noexcept {
    switch (kind_) {
      case kind::one:
        return acc + g;
      case kind::two:
        return acc + g * g;
      case kind::infinity:
        return std::max(acc, g);
      case kind::general:
        break;
    }
    return acc + std::pow(g, p_);
  }
  /// True distance -> reduced form (monotone).
  Scalar reduce(Scalar d) const noexcept {
    switch (kind_) {
      case kind::one:
      case kind::infinity:
        return d;
      case kind::two:
        return d * d;
      case kind::general:
        break;
    }
    return std::pow(d, p_);
  }
  /// Reduced form -> true distance (monotone).
  Scalar unreduce(Scalar r) const noexcept {
    switch (kind_) {
      case kind::one:
      case kind::infinity:
        return r;
      case kind::two:
        return std::sqrt(r);
      case kind::general:
        break;
    }
    return std::pow(r, inverse_);
  }

 private:
  enum class kind : std::uint8_t { one, two, infinity, general };
  Scalar p_;
  Scalar inverse_ = 0;
  kind kind_ = kind::general;
};

}  // namespace cknn::detail
