#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/space.hpp -- what a metric space must provide to be searched by kd_tree and linear.
//
// A space has two faces. The public one is `key_type`, `distance_type` and `distance(a, b)`. The
// tree-facing one (the "space protocol", below) works on a key's *stored form*: `dimension()`
// plain scalars written by `encode`, so that leaves hold keys as flat scalar arrays (no aligned
// Eigen objects, no pointer chasing), and on a node's *region*: `region_size()` scalar cells that
// grow (`region_grow`, monotone; the tree shrinks a leaf's region only by storing cells computed
// the same way from its live keys), plus `context_size` immutable bytes (the SO(3) volume a node lies in). Every
// function of the protocol is const and thread-safe; region functions take the cell type as a
// template parameter so that one space serves the atomic and the plain policies.
//
// Distances come in a *reduced* form that is monotone in the true distance (the squared distance
// for L2) so that scans compare without a square root; `unreduce` turns it back, `reduce` goes
// forward. Optionally a space may offer `rdistance_capped(a, b, cap)`: rdistance, or any value
// above cap once the distance is known to exceed it (cartesian products stop summing there, SO(3)
// rejects from the chord); `region_rbound_capped(cells, ctx, q, cap)`, the same for bounds; and,
// as a component of a product, `distance_within(a, b, budget)`: the true distance, or +inf once
// it exceeds budget. Queries pass their current cut-off as the cap; an accepted distance is exact.
// Adding a space is one header that satisfies `cknn::space` and one entry in the typed tests.
//
//   static_assert(cknn::space<cknn::se3<>>);
//   cknn::se3<> s{1.0, 100.0};     // position weight 1, rotation weight 100
//   double d = s.distance(a, b);
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "detail/sync.hpp"

namespace cknn {

/// A split a space proposes for a node: an axis of the space and the extent of the node's region
/// along it, in units of the space's distance (cartesian products weight it).
template <class Scalar>
struct split_candidate {
  std::size_t axis;
  Scalar extent;
};

/// How a node is split along an axis.
enum class split_kind : std::uint8_t {
  binary,  ///< two children: keys whose `coordinate` is below / at or above the split value
  volume,  ///< four children, one per SO(3) volume (`volume` of a key picks it)
};

// clang-format off
template <class S>
concept space = std::copy_constructible<S> && requires(
    const S& s, const typename S::key_type& k, typename S::scalar* out, const typename S::scalar* p,
    detail::cell<typename S::scalar, true>* cells, const detail::cell<typename S::scalar, true>* ccells,
    std::int8_t* ctx, const std::int8_t* cctx, std::size_t axis, typename S::scalar x) {
  typename S::key_type;                        // what users store and query with
  typename S::scalar;                          // float or double: the stored form's scalar
  requires std::floating_point<typename S::scalar>;
  requires std::same_as<typename S::distance_type, typename S::scalar>;
  { S::context_size } -> std::convertible_to<std::size_t>;  // immutable bytes per region
  { s.distance(k, k) } -> std::same_as<typename S::distance_type>;   // the metric
  { s.dimension() } -> std::same_as<std::size_t>;         // scalars in the stored form
  { s.region_point_size() } -> std::same_as<std::size_t>; // scalars in the region form
  { s.region_size() } -> std::same_as<std::size_t>;       // cells in a region
  { s.axis_count() } -> std::same_as<std::size_t>;        // split axes
  s.encode(k, out);                            // validate k (std::invalid_argument) and store it
  s.to_region_point(p, out);                   // stored form -> region form
  { s.rdistance(p, p) } -> std::same_as<typename S::scalar>;  // reduced distance of stored forms
  { s.reduce(x) } -> std::same_as<typename S::scalar>;        // true -> reduced (monotone)
  { s.unreduce(x) } -> std::same_as<typename S::scalar>;      // reduced -> true (monotone)
  s.region_clear(cells, ctx);                  // the empty region, no context
  s.region_grow(cells, cctx, p);               // grow to hold a region point (monotone)
  { s.region_rbound(ccells, cctx, p) } -> std::same_as<typename S::scalar>;  // reduced lower
                                               // bound on the distance from a stored key
  { s.region_contains(ccells, cctx, p) } -> std::same_as<bool>;  // for invariant checks
  { s.best_split(ccells, cctx) } -> std::same_as<split_candidate<typename S::scalar>>;
  { s.kind_of(axis) } -> std::same_as<split_kind>;
  { s.coordinate(axis, p) } -> std::same_as<typename S::scalar>;  // binary axes
  { s.volume(axis, p) } -> std::same_as<int>;                     // volume axes: 0..3
  s.enter_volume(ctx, axis, 0);                // record in a child's context that it is volume v
};
// clang-format on

}  // namespace cknn
