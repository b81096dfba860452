#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// Test support: random keys for every space in several adversarial shapes, a space factory, and
// the comparison of a structure's answers with brute force.
#include <gtest/gtest.h>
#include <cknn/cknn.hpp>

#include "joint_space.hpp"  // a space from outside the library (examples/)

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <string>
#include <tuple>
#include <vector>

namespace cknn_test {

/// Shapes of data sets.
enum class shape {
  uniform,     // uniform over the space (R^n: the cube [-1, 1]^n)
  clustered,   // tight clusters around a few centres
  duplicates,  // few distinct keys, each repeated many times
  grid,        // coordinates on a coarse grid: many keys exactly on split planes
  antipodal,   // SO(3): pairs q / -q and near-antipodal copies (other spaces: uniform)
  border,      // SO(3): two components of equal largest magnitude (other spaces: uniform)
};
inline const char* name(shape s) {
  switch (s) {
    case shape::uniform:
      return "uniform";
    case shape::clustered:
      return "clustered";
    case shape::duplicates:
      return "duplicates";
    case shape::grid:
      return "grid";
    case shape::antipodal:
      return "antipodal";
    case shape::border:
      return "border";
  }
  return "?";
}
inline constexpr shape all_shapes[] = {shape::uniform, shape::clustered, shape::duplicates,
                                       shape::grid,    shape::antipodal, shape::border};

using rng_t = std::mt19937_64;

/// Key generator and default instance per space.
template <class Space>
struct gen;

template <class Base>
struct minkowski_gen {
  template <class Space>
  static typename Space::key_type key(const Space& s, rng_t& rng, shape sh) {
    using scalar = typename Space::scalar;
    const auto n = static_cast<Eigen::Index>(s.dimension());
    typename Space::key_type k(n);
    std::uniform_real_distribution<double> u(-1, 1);
    std::normal_distribution<double> g(0, 0.01);
    std::uniform_int_distribution<int> pick(0, 4), grid(-2, 2);
    switch (sh) {
      case shape::clustered: {
        const int c = pick(rng);
        for (Eigen::Index i = 0; i < n; ++i) k[i] = scalar(0.3 * (c - 2) + g(rng));
        break;
      }
      case shape::duplicates: {
        const int c = pick(rng);
        for (Eigen::Index i = 0; i < n; ++i) k[i] = scalar(0.25 * c - 0.1 * double(i));
        break;
      }
      case shape::grid:
        for (Eigen::Index i = 0; i < n; ++i) k[i] = scalar(0.5 * grid(rng));
        break;
      default:
        for (Eigen::Index i = 0; i < n; ++i) k[i] = scalar(u(rng));
    }
    return k;
  }
};

template <int N, class S>
struct gen<cknn::l1<N, S>> : minkowski_gen<void> {
  static cknn::l1<N, S> make() { return {}; }
};
template <int N, class S>
struct gen<cknn::l2<N, S>> : minkowski_gen<void> {
  static cknn::l2<N, S> make() {
    if constexpr (N == Eigen::Dynamic)
      return cknn::l2<N, S>{6};
    else
      return {};
  }
};
template <int N, class S>
struct gen<cknn::linf<N, S>> : minkowski_gen<void> {
  static cknn::linf<N, S> make() { return {}; }
};
template <int N, int P, class S>
struct gen<cknn::lp<N, P, S>> : minkowski_gen<void> {
  static cknn::lp<N, P, S> make() { return {}; }
};

template <class S>
struct gen<cknn::so2<S>> {
  static cknn::so2<S> make() { return {}; }
  static S key(const cknn::so2<S>&, rng_t& rng, shape sh) {
    constexpr double pi = std::numbers::pi;
    std::uniform_real_distribution<double> u(-3 * pi, 3 * pi);
    std::normal_distribution<double> g(0, 0.01);
    std::uniform_int_distribution<int> pick(0, 3), grid(-8, 8);
    switch (sh) {
      case shape::clustered:
        return S(pick(rng) % 2 ? pi + g(rng) : -pi + g(rng));  // across the cut
      case shape::duplicates:
        return S(pick(rng) * 1.5 - 2);
      case shape::grid:
        return S(grid(rng) * pi / 4);
      default:
        return S(u(rng));
    }
  }
};

template <class S>
struct gen<cknn::so3<S>> {
  using quat = Eigen::Quaternion<S>;
  static cknn::so3<S> make() { return {}; }
  static quat normalized(double w, double x, double y, double z) {
    const double n = std::sqrt(w * w + x * x + y * y + z * z);
    return quat(S(w / n), S(x / n), S(y / n), S(z / n));
  }
  static quat uniform(rng_t& rng) {
    std::normal_distribution<double> g;
    return normalized(g(rng), g(rng), g(rng), g(rng));
  }
  static quat key(const cknn::so3<S>&, rng_t& rng, shape sh) {
    std::normal_distribution<double> g(0, 1), small(0, 0.02);
    std::uniform_int_distribution<int> pick(0, 4), sign(0, 1), comp(0, 3), grid(-2, 2);
    switch (sh) {
      case shape::clustered: {
        rng_t centre_rng(static_cast<std::uint64_t>(pick(rng)));
        const quat c = uniform(centre_rng);
        return normalized(c.w() + small(rng), c.x() + small(rng), c.y() + small(rng),
                          c.z() + small(rng));
      }
      case shape::duplicates: {
        rng_t centre_rng(static_cast<std::uint64_t>(100 + pick(rng)));
        quat c = uniform(centre_rng);
        if (sign(rng)) c.coeffs() = -c.coeffs();  // the same rotation, both signs
        return c;
      }
      case shape::grid: {
        double c[4];
        do {
          for (double& x : c) x = grid(rng);
        } while (c[0] == 0 && c[1] == 0 && c[2] == 0 && c[3] == 0);
        return normalized(c[0], c[1], c[2], c[3]);
      }
      case shape::antipodal: {
        rng_t centre_rng(static_cast<std::uint64_t>(200 + pick(rng) * 7 + comp(rng)));
        quat c = uniform(centre_rng);
        const double s = sign(rng) ? -1 : 1;
        const double e = sign(rng) ? 0 : 1e-7;  // exact antipode or a near one
        return normalized(s * c.w() + e * g(rng), s * c.x() + e * g(rng), s * c.y() + e * g(rng),
                          s * c.z() + e * g(rng));
      }
      case shape::border: {
        double c[4];
        const double a = std::abs(g(rng)) + 0.5;
        for (double& x : c) x = g(rng) * 0.3;
        const int i = comp(rng);
        int j = comp(rng);
        if (j == i) j = (i + 1) % 4;
        c[i] = sign(rng) ? a : -a;
        c[j] = sign(rng) ? a : -a;
        return normalized(c[3], c[0], c[1], c[2]);  // Eigen's (w, x, y, z)
      }
      default:
        return uniform(rng);
    }
  }
};

template <class... Spaces>
struct gen<cknn::cartesian<Spaces...>> {
  using space = cknn::cartesian<Spaces...>;
  static space make() {
    using scalar = typename space::scalar;
    std::array<scalar, sizeof...(Spaces)> w{};
    for (std::size_t i = 0; i < w.size(); ++i) w[i] = scalar(i == 0 ? 1.0 : 0.5 + 1.5 * double(i));
    return space{std::tuple<Spaces...>{gen<Spaces>::make()...}, w};
  }
  static typename space::key_type key(const space& s, rng_t& rng, shape sh) {
    return [&]<std::size_t... I>(std::index_sequence<I...>) {
      typename space::key_type k;
      ((std::get<I>(k) = gen<Spaces>::key(s.template component<I>(), rng, sh)), ...);
      return k;
    }
    (std::index_sequence_for<Spaces...>{});
  }
};

/// R^N with a run-time exponent: p = 2.5 (pow per coordinate) for fixed N, +inf for dynamic N.
template <int N, class S>
struct gen<cknn::lp_norm<N, S>> : minkowski_gen<void> {
  static cknn::lp_norm<N, S> make() {
    if constexpr (N == Eigen::Dynamic)
      return cknn::lp_norm<N, S>{5, std::numeric_limits<S>::infinity()};
    else
      return cknn::lp_norm<N, S>{S(2.5)};
  }
};

/// A periodic box with periods 1, 2, 3, ...: keys uniform over three periods (they wrap),
/// clustered across the wrap at 0, duplicated, or on a grid of quarter periods (keys on split
/// planes, and on both sides of the wrap).
template <int N, class S>
struct gen<cknn::torus<N, S>> {
  static cknn::torus<N, S> make() {
    const Eigen::Index n = N == Eigen::Dynamic ? 4 : N;
    typename cknn::torus<N, S>::key_type periods(n);
    for (Eigen::Index i = 0; i < n; ++i) periods[i] = S(i + 1);
    return cknn::torus<N, S>{periods, N == Eigen::Dynamic ? S(1) : S(2)};
  }
  static typename cknn::torus<N, S>::key_type key(const cknn::torus<N, S>& s, rng_t& rng,
                                                  shape sh) {
    const auto& l = s.periods();
    typename cknn::torus<N, S>::key_type k(l.size());
    std::uniform_real_distribution<double> u(-1, 2);
    std::normal_distribution<double> g(0, 0.01);
    std::uniform_int_distribution<int> pick(0, 3), grid(-4, 8);
    for (Eigen::Index i = 0; i < l.size(); ++i) {
      const double period = double(l[i]);
      switch (sh) {
        case shape::clustered:
          k[i] = S(period * double(pick(rng) % 2) + g(rng));
          break;
        case shape::duplicates:
          k[i] = S(period * 0.25 * double(pick(rng)));
          break;
        case shape::grid:
          k[i] = S(period * 0.25 * double(grid(rng)));
          break;
        default:
          k[i] = S(period * u(rng));
      }
    }
    return k;
  }
};

/// Joint angles of a planar arm: uniform over three turns, clustered across the cut at +-pi,
/// duplicated, or on a grid of multiples of pi / 4 (keys on split planes, and +-pi both).
template <std::size_t N>
struct gen<arm::joint_space<N>> {
  static arm::joint_space<N> make() {
    std::array<double, N> w;
    for (std::size_t i = 0; i < N; ++i) w[i] = 2.0 / double(i + 1);
    return arm::joint_space<N>{w};
  }
  static std::array<double, N> key(const arm::joint_space<N>&, rng_t& rng, shape sh) {
    constexpr double pi = std::numbers::pi;
    std::uniform_real_distribution<double> u(-3 * pi, 3 * pi);
    std::normal_distribution<double> g(0, 0.01);
    std::uniform_int_distribution<int> pick(0, 3), grid(-4, 4);
    std::array<double, N> k;
    for (double& x : k) {
      switch (sh) {
        case shape::clustered:
          x = pick(rng) % 2 ? pi + g(rng) : -pi + g(rng);
          break;
        case shape::duplicates:
          x = pick(rng) * 1.5 - 2;
          break;
        case shape::grid:
          x = grid(rng) * pi / 4;
          break;
        default:
          x = u(rng);
      }
    }
    return k;
  }
};

/// The SE(3) setting of the paper: weights (1, 100), position in [-250, 250]^3 for uniform data.
inline cknn::se3<> paper_se3() { return cknn::se3<>{1.0, 100.0}; }

/// The distance through the stored forms, exactly as the structures compute it.
template <class Space>
typename Space::scalar stored_distance(const Space& s, const typename Space::key_type& a,
                                       const typename Space::key_type& b) {
  std::vector<typename Space::scalar> x(s.dimension()), y(s.dimension());
  s.encode(a, x.data());
  s.encode(b, y.data());
  return s.unreduce(s.rdistance(x.data(), y.data()));
}

/// Whether two result lists agree: same length, the same distance at every rank, and every
/// returned value really at its returned distance (so the value sets agree up to ties).
template <class Space, class N>
::testing::AssertionResult same_results(const Space& s, const typename Space::key_type& q,
                                        const std::vector<N>& got, const std::vector<N>& want) {
  if (got.size() != want.size())
    return ::testing::AssertionFailure()
           << got.size() << " results, brute force has " << want.size();
  for (std::size_t i = 0; i < got.size(); ++i) {
    if (got[i].distance != want[i].distance)
      return ::testing::AssertionFailure() << "rank " << i << ": distance " << got[i].distance
                                           << ", brute force " << want[i].distance;
    if (stored_distance(s, q, got[i].value) != got[i].distance)
      return ::testing::AssertionFailure()
             << "rank " << i << ": returned distance is not the value's";
  }
  return ::testing::AssertionSuccess();
}

}  // namespace cknn_test
