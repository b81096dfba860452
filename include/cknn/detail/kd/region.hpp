#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/region.hpp -- the tree's side of a region: the box cells it owns and the
// contexts of volume spaces.
//
// A region is the box of the region points below a link: cell i is the least and cell rp + i the
// greatest coordinate i. Boxes only grow while they are shared ([region.grow]: relaxed CAS-min
// and CAS-max, published by the release store that publishes the value that needed them); they
// shrink only under a leaf lock ([region.tighten], kd/split.hpp). The space reads them through a
// region_view and never writes them. Contexts are immutable once their link is built.
// Thread contract: grow may run from any number of threads at once; clear and the context
// functions only on links that are not yet shared.
//
//   clear_box(cells, rp);           // the empty box, before the link is shared
//   grow_box(cells, rp, point);     // [region.grow]
#include <cstddef>
#include <cstdint>
#include <limits>
#include <utility>

#include "../../space.hpp"
#include "../inline.hpp"

namespace cknn::detail::kd {

/// The empty box (lower bounds +inf, upper bounds -inf). Relaxed: a box is cleared before its
/// link is shared, and published with it ([branch.publish]). Fixed: rp, where it is known at
/// compile time (0 otherwise).
template <std::size_t Fixed, class Cell,
          class Scalar = decltype(std::declval<Cell&>().load(std::memory_order_relaxed))>
void clear_box(Cell* cells, std::size_t rp) noexcept {
  if constexpr (Fixed != 0) rp = Fixed;
  for (std::size_t i = 0; i < rp; ++i) {
    cells[i].store(std::numeric_limits<Scalar>::infinity(), std::memory_order_relaxed);
    cells[rp + i].store(-std::numeric_limits<Scalar>::infinity(), std::memory_order_relaxed);
  }
}

/// [region.grow]: grows the box to hold region point p. The CAS loops are relaxed
/// (detail/sync.hpp); the release store that publishes the value below makes them visible.
/// Fixed as for clear_box.
template <std::size_t Fixed, class Cell, class Scalar>
CKNN_ALWAYS_INLINE void grow_box(Cell* cells, std::size_t rp, const Scalar* p) noexcept {
  if constexpr (Fixed != 0) rp = Fixed;
  for (std::size_t i = 0; i < rp; ++i) {
    cells[i].lower(p[i]);
    cells[rp + i].raise(p[i]);
  }
}

/// Whether region r's box holds region point p (for verify, on a quiescent tree).
template <class Region, class Scalar>
bool box_contains(const Region& r, std::size_t rp, const Scalar* p) noexcept {
  for (std::size_t i = 0; i < rp; ++i)
    if (!(r.lo(i) <= p[i] && p[i] <= r.hi(i))) return false;
  return true;
}

/// The context of the whole space (the root's): the space's own for volume spaces.
template <class Space>
void clear_context(const Space& s, std::int8_t* ctx) noexcept {
  if constexpr (declares<Space>(feature::volumes))
    s.clear_context(ctx);
  else
    ctx[0] = 0;
}

/// Whether a split on axis makes four volume children.
template <class Space>
bool is_volume_axis(const Space& s, std::size_t axis) noexcept {
  if constexpr (declares<Space>(feature::volumes))
    return s.is_volume_axis(axis);
  else
    return (void)s, (void)axis, false;
}

/// A child's context: ctx inside volume v of axis (volume spaces only; a no-op elsewhere).
template <class Space>
void enter_volume(const Space& s, std::int8_t* ctx, std::size_t axis, int v) noexcept {
  if constexpr (declares<Space>(feature::volumes))
    s.enter_volume(ctx, axis, v);
  else
    (void)s, (void)ctx, (void)axis, (void)v;
}

/// The child of a volume split on axis that region point p lies below.
template <class Scalar>
std::size_t volume_of(std::size_t axis, const Scalar* p) noexcept {
  return static_cast<std::size_t>(p[axis]);
}

}  // namespace cknn::detail::kd
