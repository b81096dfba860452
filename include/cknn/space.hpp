#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/space.hpp -- what a metric space provides to be searched by kd_tree and linear.
//
// A space has three layers, each a concept:
//   metric_space  the key, its stored form (`dimension()` flat scalars written by `encode`) and
//                 the distance, as a *reduced* distance that is monotone in the true one (the
//                 squared distance for L2), so that scans compare without a square root.
//                 `linear` needs only this.
//   space         what a kd-tree adds: a key's *region point* (`region_point_size()` scalars)
//                 and, over a read-only `region_view` of a region (the box [lo(i), hi(i)] of the
//                 region points below a node), a lower bound on the distance from a query and
//                 the axis to split. Axis i splits at region-point coordinate i.
//   volume_space  an opt-in (declared with `feature::volumes`): axes whose split makes four
//                 children, one per value of that coordinate, each with an immutable context
//                 (SO(3)'s four volumes).
// The tree owns every region box and every atomic: it grows boxes, publishes them and hands the
// space plain scalars. Each speed-up a space offers is declared in `features` and checked against
// its concept at the class head of kd_tree and linear, so a misspelt member is a compile error.
// docs/spaces.md walks through writing a space; examples/custom_space.cpp is a complete one.
//
//   static_assert(cknn::space<cknn::se3<>>);
//   cknn::se3<> s{1.0, 100.0};     // position weight 1, rotation weight 100
//   double d = s.distance(a, b);
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <type_traits>

namespace cknn {

/// A split a space proposes for a region: an axis (a region-point coordinate) and the region's
/// extent along it, in units of the space's distance (cartesian products weight it).
template <class Scalar>
struct split_candidate {
  std::size_t axis;
  Scalar extent;
};

/// The optional members a space declares in `static constexpr cknn::feature features`.
enum class feature : unsigned {
  none = 0,
  volumes = 1,          ///< volume_space: volume axes and contexts
  capped_distance = 2,  ///< rdistance_capped(a, b, cap)
  capped_bound = 4,     ///< region_rbound_capped(region, q, cap)
  distance_within = 8,  ///< distance_within(a, b, budget), used by cartesian products
  distance_floor = 16,  ///< distance_floor_sq(a, b), used by cartesian products
};
constexpr feature operator|(feature a, feature b) noexcept {
  return static_cast<feature>(static_cast<unsigned>(a) | static_cast<unsigned>(b));
}
/// The features S declares (none if it has no `features` member).
template <class S>
constexpr feature features_of() noexcept {
  if constexpr (requires { S::features; })
    return S::features;
  else
    return feature::none;
}
/// Whether S declares feature f.
template <class S>
constexpr bool declares(feature f) noexcept {
  return (static_cast<unsigned>(features_of<S>()) & static_cast<unsigned>(f)) != 0;
}

/// A read-only view of a region, as the tree passes it to a space: `lo(i)` and `hi(i)` bound
/// region-point coordinate i of every key below the node (lo > hi: no key yet), and `context()`
/// is the region's immutable context (volume spaces; otherwise unused). Values are plain
/// scalars; a bound computed from them is valid for every key the caller has synchronised with.
template <class R, class Scalar>
concept region_view = requires(const R& r, std::size_t i) {
  { r.lo(i) } -> std::same_as<Scalar>;
  { r.hi(i) } -> std::same_as<Scalar>;
  { r.context() } -> std::same_as<const std::int8_t*>;
  { r.offset(i, i) } -> std::same_as<R>;  // the view of coordinates from i, context from byte i
};

namespace detail {
/// Bytes of context per region: S::context_size for volume spaces, else 0.
template <class S>
constexpr std::size_t context_size_of() noexcept {
  if constexpr (requires { S::context_size; })
    return S::context_size;
  else
    return 0;
}

/// S::region_point_size() where it is a constant expression without an object (a static
/// constexpr member: fixed-size spaces), else 0.
template <class S>
constexpr std::size_t fixed_region_point_size() noexcept {
  if constexpr (requires { std::integral_constant<std::size_t, S::region_point_size()>{}; })
    return S::region_point_size();
  else
    return 0;
}

/// Region-point coordinates a region's box bounds: all of them, but for volume spaces' labels.
template <class S>
std::size_t box_size_of(const S& s) noexcept {
  if constexpr (declares<S>(feature::volumes))
    return s.box_size();
  else
    return s.region_point_size();
}
/// box_size_of where it is fixed at compile time (static constexpr members), else 0.
template <class S>
constexpr std::size_t fixed_box_size() noexcept {
  if constexpr (!declares<S>(feature::volumes))
    return fixed_region_point_size<S>();
  else if constexpr (requires { std::integral_constant<std::size_t, S::box_size()>{}; })
    return S::box_size();
  else
    return 0;
}

/// A region_view over plain arrays, used to check the concepts below and by tests.
template <class Scalar>
struct plain_region {
  const Scalar* lo_;
  const Scalar* hi_;
  const std::int8_t* context_;
  Scalar lo(std::size_t i) const noexcept { return lo_[i]; }
  Scalar hi(std::size_t i) const noexcept { return hi_[i]; }
  const std::int8_t* context() const noexcept { return context_; }
  plain_region offset(std::size_t coordinate, std::size_t byte) const noexcept {
    return {lo_ + coordinate, hi_ + coordinate, context_ + byte};
  }
};
}  // namespace detail

// clang-format off
/// Key, stored form and metric: enough for `linear`.
template <class S>
concept metric_space = std::copy_constructible<S> && requires(
    const S& s, const typename S::key_type& k, typename S::scalar* out,
    const typename S::scalar* p, typename S::scalar x) {
  typename S::key_type;                                   // what users store and query with
  typename S::scalar;                                     // float or double
  requires std::floating_point<typename S::scalar>;
  requires std::same_as<typename S::distance_type, typename S::scalar>;
  { s.distance(k, k) } -> std::same_as<typename S::distance_type>;  // the metric
  { s.dimension() } -> std::same_as<std::size_t>;         // scalars in the stored form
  s.encode(k, out);                                       // validate k (invalid_argument), store
  { s.rdistance(p, p) } -> std::same_as<typename S::scalar>;  // reduced distance, stored forms
  { s.reduce(x) } -> std::same_as<typename S::scalar>;        // true -> reduced (monotone)
  { s.unreduce(x) } -> std::same_as<typename S::scalar>;      // reduced -> true (monotone)
};

/// A metric space a kd-tree can partition.
template <class S>
concept space = metric_space<S> && requires(
    const S& s, const typename S::scalar* p, typename S::scalar* out,
    const detail::plain_region<typename S::scalar>& r) {
  { s.region_point_size() } -> std::same_as<std::size_t>;  // scalars in a region point
  s.to_region_point(p, out);                               // stored form -> region point
  { s.region_rbound(r, p) } -> std::same_as<typename S::scalar>;  // reduced lower bound on the
                                                     // distance from stored key p to the region
  { s.best_split(r) } -> std::same_as<split_candidate<typename S::scalar>>;  // axis to split
};

/// feature::volumes: some axes split four ways, child v holding the keys whose region-point
/// coordinate on that axis is v (0..3), and each region carries `context_size` immutable bytes.
/// Its region point is box coordinates [0, box_size()), which regions bound, then volume labels.
template <class S>
concept volume_space = space<S> && requires(const S& s, std::int8_t* ctx, std::size_t axis, int v) {
  requires S::context_size >= 1;
  { s.box_size() } -> std::same_as<std::size_t>;    // leading region-point coordinates boxed
  s.clear_context(ctx);                              // the context of the whole space
  { s.is_volume_axis(axis) } -> std::same_as<bool>;
  s.enter_volume(ctx, axis, v);                      // a child's context: inside volume v too
};

/// feature::capped_distance: rdistance, or any value above cap once the distance exceeds it.
template <class S>
concept capped_distance_space = metric_space<S> &&
    requires(const S& s, const typename S::scalar* p, typename S::scalar cap) {
  { s.rdistance_capped(p, p, cap) } -> std::same_as<typename S::scalar>;
};

/// feature::capped_bound: region_rbound, or any value above cap once the bound exceeds it.
template <class S>
concept capped_bound_space = space<S> && requires(const S& s, const typename S::scalar* p,
    const detail::plain_region<typename S::scalar>& r, typename S::scalar cap) {
  { s.region_rbound_capped(r, p, cap) } -> std::same_as<typename S::scalar>;
};

/// feature::distance_within: the true distance, or +inf once it exceeds budget.
template <class S>
concept distance_within_space = metric_space<S> &&
    requires(const S& s, const typename S::scalar* p, typename S::scalar budget) {
  { s.distance_within(p, p, budget) } -> std::same_as<typename S::scalar>;
};

/// feature::distance_floor: a lower bound on the squared true distance from products and sums.
template <class S>
concept distance_floor_space = metric_space<S> && requires(const S& s, const typename S::scalar* p) {
  { s.distance_floor_sq(p, p) } -> std::same_as<typename S::scalar>;
};
// clang-format on

namespace detail {
/// Checks at a class head that every feature S declares has its members with the right
/// signatures, and that S declares every optional member it has (otherwise it would go unused).
template <class S>
struct checked_features {
  static_assert(!declares<S>(feature::volumes) || volume_space<S>,
                "cknn: the space declares feature::volumes but does not satisfy "
                "cknn::volume_space (context_size, clear_context, is_volume_axis, enter_volume)");
  static_assert(!declares<S>(feature::capped_distance) || capped_distance_space<S>,
                "cknn: the space declares feature::capped_distance but has no "
                "scalar rdistance_capped(const scalar*, const scalar*, scalar) const");
  static_assert(!declares<S>(feature::capped_bound) || capped_bound_space<S>,
                "cknn: the space declares feature::capped_bound but has no "
                "scalar region_rbound_capped(const Region&, const scalar*, scalar) const");
  static_assert(!declares<S>(feature::distance_within) || distance_within_space<S>,
                "cknn: the space declares feature::distance_within but has no "
                "scalar distance_within(const scalar*, const scalar*, scalar) const");
  static_assert(!declares<S>(feature::distance_floor) || distance_floor_space<S>,
                "cknn: the space declares feature::distance_floor but has no "
                "scalar distance_floor_sq(const scalar*, const scalar*) const");
  static_assert(declares<S>(feature::volumes) || context_size_of<S>() == 0,
                "cknn: the space has a context_size but does not declare feature::volumes");
  static_assert(
      declares<S>(feature::capped_distance) ||
          !requires(const S& s, const typename S::scalar* p) {
            s.rdistance_capped(p, p, typename S::scalar{});
          },
      "cknn: the space has rdistance_capped but does not declare "
      "feature::capped_distance");
  static_assert(
      declares<S>(feature::distance_within) ||
          !requires(const S& s, const typename S::scalar* p) {
            s.distance_within(p, p, typename S::scalar{});
          },
      "cknn: the space has distance_within but does not declare "
      "feature::distance_within");
  static_assert(
      declares<S>(feature::distance_floor) ||
          !requires(const S& s, const typename S::scalar* p) { s.distance_floor_sq(p, p); },
      "cknn: the space has distance_floor_sq but does not declare "
      "feature::distance_floor");
  static constexpr bool ok = true;
};

/// The reduced distance of stored keys a and b or, where the space declares capped_distance,
/// possibly any value above cap once the distance exceeds it. An accepted distance is exact.
template <class Space>
typename Space::scalar reduced_distance(const Space& s, const typename Space::scalar* a,
                                        const typename Space::scalar* b,
                                        typename Space::scalar cap) {
  if constexpr (declares<Space>(feature::capped_distance))
    return s.rdistance_capped(a, b, cap);
  else
    return s.rdistance(a, b);
}

/// The reduced lower bound from stored key q to region r or, where the space declares
/// capped_bound, possibly any value above cap once the bound exceeds it.
template <class Space, class Region>
typename Space::scalar reduced_bound(const Space& s, const Region& r,
                                     const typename Space::scalar* q, typename Space::scalar cap) {
  if constexpr (declares<Space>(feature::capped_bound))
    return s.region_rbound_capped(r, q, cap);
  else
    return s.region_rbound(r, q);
}
}  // namespace detail

}  // namespace cknn
