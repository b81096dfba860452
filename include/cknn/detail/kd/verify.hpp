#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/verify.hpp -- the shape of a kd-tree and the check of its invariants.
//
// `collect_stats` measures a tree (depth, leaves, fill, memory); `verify_below` checks that every
// region holds the keys below it, every key lies on its side of every split above it and below
// the volume it belongs to, and leaves are within capacity. Both read a quiescent tree: no
// operation may run meanwhile.
// Thread contract: call only while no other thread uses the tree.
//
//   cknn::tree_stats s;
//   collect_stats(c, c.root->child.load(std::memory_order_acquire), 1, s);
#include <algorithm>
#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <vector>

#include "../scratch.hpp"
#include "layout.hpp"
#include "region.hpp"

namespace cknn::detail::kd {

/// Adds the shape of the subtree n, whose root lies at `depth`, to s (a cknn::tree_stats).
template <class C, class Stats>
void collect_stats(const C& c, const node* n, std::size_t depth, Stats& s) {
  const auto& lay = c.layout;
  s.depth = std::max(s.depth, depth);
  if (lay.kind(n) == node_kind::leaf) {
    ++s.leaves;
    const std::size_t live = lay.live_count(n);
    s.values += live;
    s.erased_slots += lay.leaf(n).size.load(std::memory_order_acquire) - live;  // [leaf.read]
    s.bytes += lay.leaf_bytes;
    return;
  }
  ++s.branches;
  s.bytes += lay.kind(n) == node_kind::branch ? lay.branch_bytes : lay.volume_bytes;
  for (std::size_t i = 0; i < arity(n); ++i)  // [child.read]
    collect_stats(c, lay.link_of(n, i)->child.load(std::memory_order_acquire), depth + 1, s);
}

[[noreturn]] inline void verify_failed(const std::string& what) {
  throw std::logic_error("cknn::verify: " + what);
}

/// Checks the subtree below link l, whose ancestors' links are `path`; adds its live values to
/// count. Throws: std::logic_error describing the first violation.
template <class C>
void verify_below(const C& c, const typename C::link* l, std::vector<const typename C::link*>& path,
                  std::size_t& count) {
  const auto& lay = c.layout;
  path.push_back(l);
  const node* n = l->child.load(std::memory_order_acquire);  // [child.read]
  if (lay.kind(n) == node_kind::leaf) {
    const std::uint32_t m = lay.leaf(n).size.load(std::memory_order_acquire);  // [leaf.read]
    if (m > C::leaf_size)
      verify_failed("leaf holds " + std::to_string(m) + " values, more than LeafSize");
    scratch<typename C::scalar> rp(lay.rp());
    for (std::uint32_t i = 0; i < m; ++i) {
      if (lay.erased(n, i)) continue;
      c.space.to_region_point(lay.key_at(n, i), rp.data());
      for (std::size_t d = 0; d < path.size(); ++d) {
        const auto* a = path[d];
        if (!box_contains(lay.view(*a), lay.box(), rp.data()))
          verify_failed("a key lies outside the region of its ancestor at depth " +
                        std::to_string(d));
        if (d + 1 == path.size()) break;
        const node* above = a->child.load(std::memory_order_acquire);  // [child.read]
        const bool first = lay.link_of(above, 0) == path[d + 1];
        if (lay.kind(above) == node_kind::branch) {
          const auto& b = lay.branch(above);
          const auto x = rp.data()[b.axis];
          if (first ? !(x <= b.split) : !(x >= b.split))
            verify_failed("a key lies on the wrong side of the split at depth " +
                          std::to_string(d));
        } else if (lay.link_of(above, volume_of(lay.volume(above).axis, rp.data())) !=
                   path[d + 1]) {
          verify_failed("a key lies below the wrong volume at depth " + std::to_string(d));
        }
      }
    }
    count += lay.live_count(n);
  } else {
    for (std::size_t i = 0; i < arity(n); ++i) verify_below(c, lay.link_of(n, i), path, count);
  }
  path.pop_back();
}

}  // namespace cknn::detail::kd
