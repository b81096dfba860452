#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/core.hpp -- the state of one kd-tree, which the operations in detail/kd/ share.
//
// `core` holds what a tree is made of: the space, the node layout, the reclaimer, the root link,
// the counters and the locks. It has no algorithm of its own: insert, split, erase, search,
// build, rebuild and verify are free functions over it, one file each, and kd_tree composes
// them. Each member says who writes it and how it is synchronised.
// Thread contract: as kd_tree's; the members are reached only through the operations.
//
//   kd::core<T, Space, Policy, 32> c{space};
//   c.root = kd::make_root_link(c);
#include <cstddef>
#include <limits>
#include <type_traits>
#include <utility>

#include "../../policy.hpp"
#include "../../space.hpp"
#include "../reclaim.hpp"
#include "../scratch.hpp"
#include "../sync.hpp"
#include "layout.hpp"
#include "nodes.hpp"

namespace cknn::detail::kd {

template <class T, class Space, class Policy, std::size_t LeafSize>
struct core {
  static_assert(space<Space>, "cknn: Space does not satisfy cknn::space (see cknn/space.hpp)");
  static_assert(checked_features<Space>::ok);
  static_assert(LeafSize >= 2 && LeafSize <= 4096, "cknn: LeafSize must be in [2, 4096]");

  using value_type = T;
  using space_type = Space;
  using policy_type = Policy;
  using scalar = typename Space::scalar;
  using traits = policy_traits<Policy>;
  template <class X>
  using cell = typename traits::template cell_type<X>;
  using layout_type = kd::layout<T, Space, Policy, LeafSize>;
  using link = typename layout_type::link;
  using leaf_body = typename layout_type::leaf_body;
  using branch_body = typename layout_type::branch_body;
  using volume_body = typename layout_type::volume_body;
  using context_t = typename layout_type::context_t;
  using atomics = typename traits::atomics;
  using lock_atomics = typename traits::lock_atomics;
  using plain_memory = typename traits::plain_memory;
  using reclaimer_type = std::conditional_t<traits::concurrent_readers, detail::reclaimer<atomics>,
                                            detail::no_reclaimer>;
  using read_guard = typename reclaimer_type::guard;
  /// An insert's root-to-leaf links: on the stack unless the tree is far out of balance.
  using insert_path = stack_vector<link*, 64>;
  static constexpr std::size_t leaf_size = LeafSize;
  static constexpr bool concurrent_readers = traits::concurrent_readers;

  explicit core(Space s)
      : space(std::move(s)), layout(space), reclaimer(&free_retired<layout_type>, &layout) {}
  core(const core&) = delete;
  core& operator=(const core&) = delete;

  /// Completed inserts minus completed erases. An erase can complete before the insert of the
  /// value it removes has counted itself (the value is visible first), so the count can dip
  /// below zero for a moment: this then says 0.
  std::size_t live() const noexcept {
    const std::size_t n = size.load(std::memory_order_relaxed);  // [size.count]
    return n > std::numeric_limits<std::size_t>::max() / 2 ? 0 : n;
  }

  /// Exchanges everything two quiescent trees' cores hold (their reclaimers drained); each
  /// reclaimer keeps freeing through its own core's layout.
  void swap_contents(core& o) noexcept(std::is_nothrow_swappable_v<Space>) {
    using std::swap;
    swap(space, o.space);
    swap(layout, o.layout);
    swap(root, o.root);
    // relaxed: neither tree is shared while it is moved.
    auto swap_cell = [](auto& a, auto& b) {
      const std::size_t x = a.load(std::memory_order_relaxed);
      a.store(b.load(std::memory_order_relaxed), std::memory_order_relaxed);
      b.store(x, std::memory_order_relaxed);
    };
    swap_cell(size, o.size);                                // [size.count]
    swap_cell(lock_waits, o.lock_waits);                    // [stats.count]
    swap_cell(rebuilds, o.rebuilds);                        // [stats.count]
    swap_cell(erased_since_survey, o.erased_since_survey);  // [survey.count]
  }

  Space space;         // immutable while the tree is shared
  layout_type layout;  // immutable while the tree is shared
  // Frees replaced nodes once no reader can hold them (concurrent only; a no-op otherwise).
  mutable reclaimer_type reclaimer;
  link* root = nullptr;  // the root link (owned); written only while the tree is not shared
  // [size.count] relaxed: completed inserts minus completed erases; nothing is published through
  // it.
  alignas(cache_line) cell<std::size_t> size{0};
  // Exclusive for writers and shared for queries under locked; no lock otherwise.
  mutable typename traits::structure_lock structure_lock;
  cell<std::size_t> lock_waits{0};  // [stats.count] relaxed: inserts that waited for a leaf
  cell<std::size_t> rebuilds{0};    // [stats.count] relaxed: subtrees rebuilt
  // [survey.count] relaxed: erases since the last survey (kd/rebuild.hpp), a heuristic trigger.
  cell<std::size_t> erased_since_survey{0};
  spin_lock<lock_atomics>
      rebuild_lock;  // one rebuild or survey at a time; erase_if holds it while it walks
  // [rebalance.pending] acq_rel exchanges: the size n of an insert that landed deeper than
  // depth_limit(n) and found rebuild_lock held, whose rebalance a later holder owes; 0 if none.
  cell<std::size_t> deep_pending{0};
};

}  // namespace cknn::detail::kd
