#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/cartesian.hpp -- weighted Cartesian products of spaces, and the se2 / se3 aliases.
//
// `cartesian<S...>` has key `std::tuple<S::key_type...>` and distance d = sum_i w_i d_i(a_i, b_i)
// with positive, finite weights chosen at run time (default 1). Its region is the product of its
// components' regions, bounded by the weighted sum of their bounds; the axes of all components
// compete for splits by weighted extent. `se2<>` is R^2 x SO(2), `se3<>` is R^3 x SO(3); the
// paper's SE(3) experiments use weights (1, 100). Components must share one Scalar.
// Thread contract: every member is const after construction and safe from any thread.
//
//   cknn::se3<> s{1.0, 100.0};
//   std::tuple<Eigen::Vector3d, Eigen::Quaterniond> a{{0, 0, 0}, Eigen::Quaterniond::Identity()};
//   double d = s.distance(a, a);   // 0
#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#include "lp.hpp"
#include "so2.hpp"
#include "so3.hpp"
#include "space.hpp"

namespace cknn {

template <class... Spaces>
struct cartesian {
  static_assert(sizeof...(Spaces) >= 1, "cknn: cartesian needs at least one component space");
  using first_space = std::tuple_element_t<0, std::tuple<Spaces...>>;
  using scalar = typename first_space::scalar;
  static_assert((std::is_same_v<typename Spaces::scalar, scalar> && ...),
                "cknn: all components of a cartesian space must use the same Scalar");
  using distance_type = scalar;
  using key_type = std::tuple<typename Spaces::key_type...>;
  static constexpr std::size_t components = sizeof...(Spaces);
  /// Whether every component's region point has a size fixed at compile time.
  static constexpr bool fixed = ((detail::fixed_region_point_size<Spaces>() != 0) && ...);
  static constexpr std::size_t context_size = (detail::context_size_of<Spaces>() + ...);
  static constexpr feature features = (context_size > 0 ? feature::volumes : feature::none) |
                                      feature::capped_distance | feature::capped_bound;

  /// Default components, all weights 1.
  cartesian() requires(std::is_default_constructible_v<Spaces>&&...)
      : cartesian(std::tuple<Spaces...>{}) {}

  /// Default components with the given weights, e.g. `se3<> s{1.0, 100.0}`.
  /// Throws: std::invalid_argument if a weight is not positive and finite.
  template <class... W>
  requires(sizeof...(W) == components && (std::is_arithmetic_v<W> && ...) &&
           (std::is_default_constructible_v<Spaces> && ...))
      cartesian(
          W... weights)  // NOLINT: implicit on purpose, so that `se3<> s{1.0, 100.0}` reads well
      : cartesian(std::tuple<Spaces...>{},
                  std::array<scalar, components>{static_cast<scalar>(weights)...}) {}

  /// Given components (e.g. `l2<Eigen::Dynamic>{7}`) and weights.
  /// Throws: std::invalid_argument if a weight is not positive and finite.
  explicit cartesian(std::tuple<Spaces...> spaces, std::array<scalar, components> weights = ones())
      : spaces_(std::move(spaces)), weights_(weights) {
    for (std::size_t i = 0; i < components; ++i) {
      if (!(std::isfinite(weights_[i]) && weights_[i] > 0))
        throw std::invalid_argument("cknn::cartesian: weight " + std::to_string(i) + " is " +
                                    std::to_string(weights_[i]) + " (must be positive and finite)");
      inverse_weights_[i] = 1 / weights_[i];
      squared_weights_[i] = weights_[i] * weights_[i];
    }
    std::size_t f = 0, r = 0, c = 0;
    for_each_component([&](auto i, const auto& s) {
      flat_[i] = f, rp_[i] = r, ctx_[i] = c;
      f += s.dimension(), r += s.region_point_size();
      c += detail::context_size_of<std::decay_t<decltype(s)>>();
    });
    flat_[components] = f, rp_[components] = r;
    for_each_component(
        [&](auto i, const auto& s) { box_ = std::max(box_, rp_[i] + detail::box_size_of(s)); });
  }

  scalar weight(std::size_t i) const { return weights_.at(i); }
  template <std::size_t I>
  const auto& component() const noexcept {
    return std::get<I>(spaces_);
  }

  distance_type distance(const key_type& a, const key_type& b) const {
    scalar d = 0;
    for_each_component([&](auto i, const auto& s) {
      d += weights_[i] * s.distance(std::get<i>(a), std::get<i>(b));
    });
    return d;
  }

  std::size_t dimension() const noexcept { return flat_[components]; }
  static constexpr std::size_t region_point_size() noexcept requires(fixed) {
    return (detail::fixed_region_point_size<Spaces>() + ...);
  }
  std::size_t region_point_size() const noexcept requires(!fixed) { return rp_[components]; }
  /// Where a component has volumes: the box covers every coordinate up to the last one a
  /// component's box covers (labels inside it are bounded too, which is harmless).
  static constexpr std::size_t box_size() noexcept requires(fixed&& context_size > 0) {
    std::size_t offset = 0, box = 0;
    ((box = std::max(box, offset + detail::fixed_box_size<Spaces>()),
      offset += detail::fixed_region_point_size<Spaces>()),
     ...);
    return box;
  }
  std::size_t box_size() const noexcept requires(!fixed && context_size > 0) { return box_; }

  /// Throws: std::invalid_argument naming the component whose key is invalid.
  void encode(const key_type& k, scalar* out) const {
    for_each_component([&](auto i, const auto& s) {
      try {
        s.encode(std::get<i>(k), out + flat_[i]);
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument("cknn::cartesian component " + std::to_string(i) + ": " +
                                    e.what());
      }
    });
  }
  void to_region_point(const scalar* p, scalar* out) const noexcept {
    for_each_component(
        [&](auto i, const auto& s) { s.to_region_point(p + flat_[i], out + rp_[i]); });
  }

  scalar rdistance(const scalar* a, const scalar* b) const noexcept {
    // The same sums as rdistance_capped, so that capped and uncapped agree to the last bit.
    return rdistance_capped(a, b, std::numeric_limits<scalar>::infinity());
  }
  /// rdistance, or a value above cap once the sum is known to exceed it: it stops after the
  /// component whose partial sum exceeds cap, and a component that can tell cheaply that its
  /// share exceeds what is left of the cap (`distance_within`, e.g. SO(3) from the chord, before
  /// any asin) answers +inf. Components are summed in order, so put the cheap ones (R^n) first.
  scalar rdistance_capped(const scalar* a, const scalar* b, scalar cap) const noexcept {
    if constexpr (all_floored) {
      // (sum_i w_i d_i)^2 >= sum_i w_i^2 d_i^2 >= sum_i w_i^2 floor_i: a key beyond the cap by
      // this sum of squares is rejected from products alone, with one branch instead of one per
      // component and no square root (docs/design.md has how often). Widened by a few ulps, as
      // below; with cap = +inf it never rejects, so rdistance agrees.
      scalar f = 0;
      for_each_component([&](auto i, const auto& s) {
        f += squared_weights_[i] * s.distance_floor_sq(a + flat_[i], b + flat_[i]);
      });
      if (f > cap * cap * (1 + 16 * std::numeric_limits<scalar>::epsilon()))
        return std::numeric_limits<scalar>::infinity();
    }
    scalar d = 0;
    bool over = false;
    for_each_component([&](auto i, const auto& s) {
      if (over) return;
      const scalar* x = a + flat_[i];
      const scalar* y = b + flat_[i];
      if constexpr (declares<std::decay_t<decltype(s)>>(feature::distance_within)) {
        // What is left of the cap for this component, widened so that rounding never makes a
        // component that is within it answer +inf: by a few ulps of the cap itself, because
        // cap - d loses the ulps of d when this component's share is small (an SE(3) key at
        // exactly the cap, far away, with almost the query's rotation), and a few of the result.
        constexpr scalar slack = 16 * std::numeric_limits<scalar>::epsilon();
        const scalar budget = (cap * (1 + slack) - d) * inverse_weights_[i] * (1 + slack);
        d += weights_[i] * s.distance_within(x, y, budget);
      } else {
        d += weights_[i] * s.unreduce(s.rdistance(x, y));
      }
      over = d > cap;
    });
    return d;
  }
  static scalar reduce(scalar d) noexcept { return d; }
  static scalar unreduce(scalar r) noexcept { return r; }

  // Regions: component i sees the coordinates and context bytes from its own offsets.
  template <region_view<scalar> Region>
  scalar region_rbound(Region r, const scalar* q) const noexcept {
    return region_rbound_capped(r, q, std::numeric_limits<scalar>::infinity());
  }
  /// region_rbound, but it stops after the component whose partial sum exceeds cap (the partial
  /// sum, a lower bound of the whole, then exceeds cap too).
  template <region_view<scalar> Region>
  scalar region_rbound_capped(Region r, const scalar* q, scalar cap) const noexcept {
    scalar b = 0;
    bool over = false;
    for_each_component([&](auto i, const auto& s) {
      if (over) return;
      b += weights_[i] * s.unreduce(s.region_rbound(r.offset(rp_[i], ctx_[i]), q + flat_[i]));
      over = b > cap;
    });
    return b;
  }
  /// The components' best splits, by weighted extent.
  template <region_view<scalar> Region>
  split_candidate<scalar> best_split(Region r) const noexcept {
    split_candidate<scalar> best{0, -std::numeric_limits<scalar>::infinity()};
    for_each_component([&](auto i, const auto& s) {
      const auto cand = s.best_split(r.offset(rp_[i], ctx_[i]));
      const scalar extent = weights_[i] * cand.extent;
      if (extent > best.extent) best = {rp_[i] + cand.axis, extent};
    });
    return best;
  }

  // Volumes (feature::volumes, where a component has them): the component's own.
  void clear_context(std::int8_t* ctx) const noexcept requires(context_size > 0) {
    for_each_component([&](auto i, const auto& s) {
      if constexpr (volume_space<std::decay_t<decltype(s)>>) s.clear_context(ctx + ctx_[i]);
    });
  }
  bool is_volume_axis(std::size_t axis) const noexcept requires(context_size > 0) {
    bool volume = false;
    with_axis(axis, [&](auto, const auto& s, std::size_t local) {
      if constexpr (volume_space<std::decay_t<decltype(s)>>) volume = s.is_volume_axis(local);
    });
    return volume;
  }
  void enter_volume(std::int8_t* ctx, std::size_t axis, int v) const noexcept
      requires(context_size > 0) {
    with_axis(axis, [&](auto i, const auto& s, std::size_t local) {
      if constexpr (volume_space<std::decay_t<decltype(s)>>)
        s.enter_volume(ctx + ctx_[i], local, v);
    });
  }

 private:
  static constexpr std::array<scalar, components> ones() noexcept {
    std::array<scalar, components> w{};
    w.fill(scalar(1));
    return w;
  }
  /// Whether every component has a cheap lower bound on its squared distance.
  static constexpr bool all_floored = (declares<Spaces>(feature::distance_floor) && ...);
  template <class F>
  void for_each_component(F&& f) const {
    [&]<std::size_t... I>(std::index_sequence<I...>) {
      (f(std::integral_constant<std::size_t, I>{}, std::get<I>(spaces_)), ...);
    }
    (std::index_sequence_for<Spaces...>{});
  }
  /// Calls f(component index, component, local axis) for the component that owns `axis`.
  template <class F>
  void with_axis(std::size_t axis, F&& f) const {
    for_each_component([&](auto i, const auto& s) {
      if (axis >= rp_[i] && axis < rp_[i + 1]) f(i, s, axis - rp_[i]);
    });
  }

  std::tuple<Spaces...> spaces_;
  std::array<scalar, components> weights_;
  std::array<scalar, components> inverse_weights_{};  // 1 / weights_, for distance budgets
  std::array<scalar, components>
      squared_weights_{};  // weights_^2, for the floor in rdistance_capped
  // Offsets of each component in the stored form, the region point (its axes) and the context;
  // the last entry of the first two is the total.
  std::array<std::size_t, components + 1> flat_{}, rp_{};
  std::array<std::size_t, components> ctx_{};
  std::size_t box_ = 0;  // box_size() where some component has volumes
};

/// SE(2) = R^2 x SO(2); key std::tuple<Eigen::Matrix<Scalar, 2, 1>, Scalar>.
template <class Scalar = double>
using se2 = cartesian<l2<2, Scalar>, so2<Scalar>>;
/// SE(3) = R^3 x SO(3); key std::tuple<Eigen::Matrix<Scalar, 3, 1>, Eigen::Quaternion<Scalar>>.
template <class Scalar = double>
using se3 = cartesian<l2<3, Scalar>, so3<Scalar>>;

}  // namespace cknn
