#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/split.hpp -- replacing a full or decayed leaf: the split (Algorithm 3) and the
// compaction.
//
// A full leaf is replaced by a branch over two new leaves split at the median of the axis the
// space proposes (a volume node over four leaves on a volume axis), or, when some of its values
// were erased, by one compacted leaf of its live values. A leaf filled in sorted order is the
// frontier of a sorted insert stream: it stays whole on one side, and the stream continues on the
// other, so that leaves left behind stay full. The caller holds the old leaf's lock, so its values
// and marks do not change, publishes the replacement with one release store, and retires the old
// leaf, which stays locked forever.
// Thread contract: split and compacted build only unshared nodes; compact_if_due publishes.
//
//   node* replacement = split(c, n, at_link, rp);   // n locked and full
//   at_link.child.store(replacement, std::memory_order_release);   // [branch.publish]
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <utility>

#include "../results.hpp"
#include "nodes.hpp"

namespace cknn::detail::kd {

/// Builds the leaf that replaces leaf n -- locked by the caller, hanging at link l, some of its
/// values erased -- holding n's live values in slot order, and tightens l's region to exactly
/// those values' keys ([region.tighten]). Nothing changes if it throws (allocation, or T's copy);
/// the new leaf is shared once the caller publishes it, and n stays locked forever.
///
/// [region.tighten] relaxed stores, one per cell. Every writer that grows a link over a leaf
/// holds that leaf's lock ([region.grow] in insert_encoded, publish_into_empty), and so does
/// this one, so no growth that a published value relies on is lost between the box computed
/// here and the stores; a stale growth by an insert that passed l while l held a branch (before a
/// rebuild put a leaf there) may be overwritten, but that insert finds its leaves replaced and
/// descends again from the root. Each cell moves from its old value to the tight one, both of
/// which hold every live key below l, so a query that reads any mix of old and new cells bounds a
/// superset of the live keys. The next holder of the new leaf's lock reads the tight cells: they
/// are sequenced before the release store that publishes the leaf, which that holder acquired.
template <class C>
node* compacted(const C& c, node* n, typename C::link& l) {
  using scalar = typename C::scalar;
  const auto& lay = c.layout;
  const std::uint32_t m = lay.leaf(n).size.load(std::memory_order_relaxed);  // guarded by the lock
  scratch<cell<scalar, no_atomics>, 64> tight(lay.region_cells());
  scratch<scalar> rp(lay.rp());
  node* fresh = make_leaf(c);
  try {
    for (std::uint32_t i = 0; i < m; ++i)
      if (!lay.erased(n, i)) append(c, fresh, nullptr, n, i);
  } catch (...) {
    free_node(lay, fresh);
    throw;
  }
  lay.clear_box(tight.data());
  const std::uint32_t kept = lay.leaf(fresh).size.load(std::memory_order_relaxed);  // unshared
  for (std::uint32_t i = 0; i < kept; ++i) {
    c.space.to_region_point(lay.key_at(fresh, i), rp.data());
    lay.grow_box(tight.data(), rp.data());
  }
  auto* r = lay.region(&l);
  for (std::size_t i = 0; i < lay.region_cells(); ++i)  // [region.tighten]
    r[i].store(tight.data()[i].load(std::memory_order_relaxed), std::memory_order_relaxed);
  return fresh;
}

/// Builds the node that replaces full leaf n hanging at link `at_link`: a branch or volume node
/// over two or four new leaves or, when some of n's values were erased, one compacted leaf. A
/// split keeps the link's region, which already holds every key below. n is locked; nothing
/// built here is shared until the caller publishes it. `incoming` is the region point of the
/// value waiting to be inserted.
template <class C>
node* split(const C& c, node* n, typename C::link& at_link, const typename C::scalar* incoming) {
  using scalar = typename C::scalar;
  constexpr std::size_t leaf_size = C::leaf_size;
  const auto& lay = c.layout;
  if (lay.live_count(n) < leaf_size) return compacted(c, n, at_link);
  scratch<scalar, leaf_size * 8> rps(leaf_size * lay.rp());  // on the stack up to 8 scalars a key
  auto rp_of = [&](std::size_t i) { return rps.data() + i * lay.rp(); };
  for (std::uint32_t i = 0; i < leaf_size; ++i) c.space.to_region_point(lay.key_at(n, i), rp_of(i));
  // The box may grow concurrently (waiting inserts grew it before they waited); any snapshot
  // only steers the choice of axis.
  const std::size_t axis = c.space.best_split(lay.view(at_link)).axis;
  node* b = nullptr;
  try {
    if (is_volume_axis(c.space, axis)) {
      b = make_volume(c, axis, lay.context(at_link));
      for (std::size_t v = 0; v < 4; ++v)  // b not yet shared
        lay.link_of(b, v)->child.store(make_leaf(c), std::memory_order_relaxed);
      for (std::size_t i = 0; i < leaf_size; ++i) {
        auto* l = lay.link_of(b, volume_of(axis, rp_of(i)));
        append(c, l->child.load(std::memory_order_relaxed), l, n, i, rp_of(i));
      }
      return b;
    }
    std::array<std::pair<scalar, std::uint32_t>, leaf_size> order;
    for (std::uint32_t i = 0; i < leaf_size; ++i) order[i] = {rp_of(i)[axis], i};
    // A leaf filled in sorted order (coordinates monotone in slot order, the waiting value
    // continuing the run) is the frontier of a sorted insert stream: keep it whole on one side.
    // Random data meets this with probability about 2 / LeafSize!, so median splits stay the rule.
    const scalar next = incoming[axis];
    bool rising = next > order[leaf_size - 1].first, falling = next < order[leaf_size - 1].first;
    for (std::size_t i = 1; i < leaf_size; ++i) {
      rising = rising && order[i - 1].first <= order[i].first;
      falling = falling && order[i - 1].first >= order[i].first;
    }
    std::size_t cut;  // order[0, cut) go left, the rest right
    scalar lo, hi;    // the split lies in [lo, hi]
    if (rising || falling) {
      const scalar edge = order[leaf_size - 1].first;
      cut = rising ? leaf_size : 0;
      lo = rising ? edge : next, hi = rising ? next : edge;
    } else {  // median split: the lower half of the coordinates left, the upper half right
      cut = leaf_size / 2;
      const auto middle = order.begin() + static_cast<std::ptrdiff_t>(cut);
      std::nth_element(order.begin(), middle, order.end());
      hi = order[cut].first;
      lo = std::max_element(order.begin(), middle)->first;
    }
    b = make_branch(c, axis, std::clamp(lo + (hi - lo) / 2, lo, hi),
                    lay.context(at_link));  // midway
    for (std::size_t i = 0; i < 2; ++i)     // b not yet shared
      lay.link_of(b, i)->child.store(make_leaf(c), std::memory_order_relaxed);
    for (std::size_t r = 0; r < leaf_size; ++r) {
      auto* l = lay.link_of(b, r < cut ? 0 : 1);
      const std::uint32_t i = order[r].second;
      append(c, l->child.load(std::memory_order_relaxed), l, n, i, rp_of(i));
    }
    return b;
  } catch (...) {
    if (b) free_subtree(lay, b);
    throw;
  }
}

/// Whether a leaf with `dead` erased and `live` live slots is compacted now, by the erase that
/// left it so: once a quarter of its live count (and at least max(2, LeafSize / 8)) is dead. A
/// query then scans at most a quarter more slots than live values in any leaf past that minimum,
/// and since a leaf starts with no dead slot, a compaction copies at most four live values per
/// erase made in that leaf since it was built.
template <std::size_t LeafSize>
constexpr bool compaction_due(std::size_t dead, std::size_t live) noexcept {
  return dead >= std::max<std::size_t>(2, LeafSize / 8) && 4 * dead >= live;
}

/// Replaces leaf n -- locked by the caller, hanging at link at -- by its compaction once
/// compaction_due; returns whether it did (n then stays locked forever and is retired). Never
/// throws: without memory for the new leaf it leaves n as it is, and the marks keep erases exact.
template <class C>
bool compact_if_due(C& c, node* n, typename C::link& at) noexcept {
  const std::uint32_t m =
      c.layout.leaf(n).size.load(std::memory_order_relaxed);  // guarded by the lock
  const std::size_t live = c.layout.live_count(n);
  if (!compaction_due<C::leaf_size>(m - live, live)) return false;
  node* fresh;
  try {
    fresh = compacted(c, n, at);
  } catch (...) {  // std::bad_alloc, or T's copy
    return false;
  }
  // [leaf.compact] release: the new leaf (copied values and keys) and the tightened region are
  // complete before any reader or writer loads it; pairs with [child.read]. The set of values
  // does not change, so this linearizes nothing; writers waiting on n see the link change and
  // move to the new leaf.
  at.child.store(fresh, std::memory_order_release);
  retire(c, n);
  return true;
}

}  // namespace cknn::detail::kd
