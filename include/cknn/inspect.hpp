#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/inspect.hpp -- looking inside a kd_tree: its shape and a check of its invariants.
//
// For tests, benchmarks and debugging, not for the query path: `stats(tree)` measures the tree
// (depth, leaves, fill, memory, waits, rebuilds) and `verify(tree)` checks every invariant the
// algorithms rely on, throwing std::logic_error at the first violation.
// Thread contract: both read a quiescent tree; no other thread may use it meanwhile.
//
//   cknn::verify(tree);                         // throws std::logic_error if broken
//   std::size_t depth = cknn::stats(tree).depth;
#include <cstddef>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "detail/kd/verify.hpp"
#include "kd_tree.hpp"

namespace cknn {

/// Shape of a tree, taken while no operation runs.
struct tree_stats {
  std::size_t values = 0;          ///< stored values
  std::size_t erased_slots = 0;    ///< slots of reachable leaves whose value was erased
  std::size_t leaves = 0;          ///< reachable leaves
  std::size_t branches = 0;        ///< reachable binary and volume branches
  std::size_t retired_leaves = 0;  ///< replaced nodes kept for concurrent readers
  std::size_t depth = 0;           ///< longest root-to-leaf path, in nodes
  std::size_t bytes = 0;           ///< node memory, retired nodes counted as leaves
  double mean_leaf_fill = 0;       ///< values per reachable leaf / LeafSize
  std::size_t lock_waits = 0;      ///< inserts that found their leaf locked at least once
  std::size_t rebuilds = 0;        ///< subtrees rebuilt (too deep, or left sparse by erases)
};

namespace detail::kd {
/// The one door to a kd_tree's core for the functions below.
struct access {
  template <class Tree>
  static const auto& core_of(const Tree& tree) noexcept {
    return tree.core_;
  }
};
}  // namespace detail::kd

/// Shape and memory of the tree. Not to be called beside other operations.
template <class T, class Space, class KeyOf, class Policy, std::size_t LeafSize>
tree_stats stats(const kd_tree<T, Space, KeyOf, Policy, LeafSize>& tree) {
  const auto& c = detail::kd::access::core_of(tree);
  tree_stats s;
  detail::kd::collect_stats(c, c.root->child.load(std::memory_order_acquire), 1,
                            s);  // [child.read]
  s.retired_leaves = c.reclaimer.pending();
  s.lock_waits = c.lock_waits.load(std::memory_order_relaxed);  // [stats.count]
  s.rebuilds = c.rebuilds.load(std::memory_order_relaxed);      // [stats.count]
  s.bytes += s.retired_leaves * c.layout.leaf_bytes;
  if (s.leaves) s.mean_leaf_fill = double(s.values) / double(s.leaves * LeafSize);
  return s;
}

/// Checks the tree's invariants: every region holds the keys below it, every key lies on its side
/// of every split above it and below the volume it belongs to, leaves are within capacity and the
/// values number size(). Not to be called beside other operations.
/// Throws: std::logic_error describing the first violation.
template <class T, class Space, class KeyOf, class Policy, std::size_t LeafSize>
void verify(const kd_tree<T, Space, KeyOf, Policy, LeafSize>& tree) {
  const auto& c = detail::kd::access::core_of(tree);
  std::vector<const typename std::decay_t<decltype(c)>::link*> path;
  std::size_t count = 0;
  detail::kd::verify_below(c, c.root, path, count);
  if (count != tree.size())
    detail::kd::verify_failed(std::to_string(count) + " values reachable, size() is " +
                              std::to_string(tree.size()));
}

}  // namespace cknn
