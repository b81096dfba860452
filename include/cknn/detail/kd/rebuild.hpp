#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/rebuild.hpp -- rebuilding live subtrees: too deep after sorted inserts, or
// decayed after erases.
//
// Median splits keep a tree balanced for random insert orders, but keys that arrive sorted all
// go to the last leaf, and erases only mark slots, so subtrees grow deep or sparse. An insert
// that lands deeper than depth_limit(n) rebuilds, scapegoat-style, the lowest ancestor subtree
// that is itself too deep for its size and whose rebuilt height brings the leaf within the limit
// (`rebalance`). Every `live / survey_period` erases, one erase surveys the tree and rebuilds each
// maximal subtree that has decayed: fewer than half of its leaves' slots live, or more than twice
// as tall as a balanced subtree of its live values (`note_erased`). A rebuild locks every leaf of
// the subtree (waiting only for writers that hold one), builds a balanced copy of its live values,
// publishes it with one release store ([rebuild.publish]), marks the old leaves replaced and
// retires the old nodes; queries never wait and read the old or the new subtree, which hold the
// same values.
// Thread contract: rebalance and note_erased may run beside every other operation; one rebuild or
// survey runs at a time per tree (a try-lock on core::rebuild_lock): a survey that finds it held
// skips, a rebalance that finds it held leaves its work to the holder ([rebalance.pending]).
//
//   if (path.size() > depth_limit<LeafSize>(n)) rebalance(c, path, n);
#include <algorithm>
#include <atomic>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <span>
#include <thread>
#include <vector>

#include "build.hpp"
#include "nodes.hpp"

namespace cknn::detail::kd {

inline std::size_t log2_ceil(std::size_t x) noexcept {
  return static_cast<std::size_t>(std::bit_width(x));
}
/// Depth (links from the root) an insert may reach before it triggers a rebuild.
template <std::size_t LeafSize>
std::size_t depth_limit(std::size_t n) noexcept {
  return 2 * log2_ceil(n / LeafSize + 1) + 6;
}

/// Live values below n (a heuristic while writers run).
template <class C>
std::size_t count_below(const C& c, const node* n) noexcept {
  if (c.layout.kind(n) == node_kind::leaf) return c.layout.live_count(n);
  std::size_t total = 0;
  for (std::size_t i = 0; i < arity(n); ++i)  // [child.read]
    total += count_below(c, c.layout.link_of(n, i)->child.load(std::memory_order_acquire));
  return total;
}

/// Locks every leaf below link l, following splits that publish while it walks; records the
/// locked leaves and the branches passed.
template <class C>
void lock_leaves(C& c, typename C::link& l, std::vector<node*>& leaves,
                 std::vector<node*>& branches) {
  for (;;) {
    node* n = l.child.load(std::memory_order_acquire);  // [child.read]
    if (c.layout.kind(n) != node_kind::leaf) {
      branches.push_back(n);
      for (std::size_t i = 0; i < arity(n); ++i)
        lock_leaves(c, *c.layout.link_of(n, i), leaves, branches);
      return;
    }
    auto& lock = c.layout.leaf(n).lock;
    if (lock.try_lock()) {  // [lock.acquire]; a leaf found locked forever was split or
      try {                 // compacted: the link shows its replacement
        leaves.push_back(n);
      } catch (...) {  // not recorded, so the caller could not unlock it: unlock it here
        lock.unlock();
        throw;
      }
      return;
    }
    C::atomics::relax();
  }
}

/// Replaces the subtree below link l by a balanced one holding the same live values. If memory
/// runs out (or a value's copy throws), unlocks what it locked and leaves the subtree as it was.
/// The caller holds rebuild_lock and a read guard.
template <class C>
void rebuild(C& c, typename C::link& l) noexcept {
  const auto& lay = c.layout;
  std::vector<node*> old_leaves, old_branches;
  std::vector<const node*> from;
  std::vector<std::uint32_t> index;
  node* fresh = nullptr;
  try {
    lock_leaves(c, l, old_leaves, old_branches);
    // Every leaf is locked: no insert or erase can change the values below l now.
    for (node* leaf : old_leaves) {
      const std::uint32_t m =
          lay.leaf(leaf).size.load(std::memory_order_relaxed);  // guarded by its lock
      for (std::uint32_t i = 0; i < m; ++i)
        if (!lay.erased(leaf, i)) from.push_back(leaf), index.push_back(i);
    }
    std::vector<typename C::scalar> rps(from.size() * lay.rp());
    for (std::size_t e = 0; e < from.size(); ++e)
      c.space.to_region_point(lay.key_at(from[e], index[e]), rps.data() + e * lay.rp());
    const stored_input<C> in{from, index, rps};
    // l's region already holds every key below it: the new subtree's root does not grow it.
    fresh = build_all(c, in, from.size(), lay.context(l), nullptr);
  } catch (...) {  // out of memory or a throwing copy: keep the old subtree, which is intact
    for (node* leaf : old_leaves) lay.leaf(leaf).lock.unlock();
    return;
  }
  // [rebuild.publish] release: the balanced subtree is complete; pairs with [child.read]. It
  // holds exactly the old subtree's live values, so no insert or erase linearizes here.
  l.child.store(fresh, std::memory_order_release);
  c.rebuilds.fetch_add(1, std::memory_order_relaxed);  // [stats.count]
  for (node* leaf : old_leaves) {
    // [leaf.replaced] release: a writer that acquires true restarts from the root and then
    // loads the new subtree (the store above is sequenced before this one).
    lay.leaf(leaf).replaced.store(true, std::memory_order_release);
  }
  for (auto* list : {&old_leaves, &old_branches})
    for (node* n : *list) retire(c, n);
}

/// Index value for "no link was rebuilt".
inline constexpr std::size_t none_rebuilt = static_cast<std::size_t>(-1);

/// Rebuilds the subtree that brings the last link of `path` (an insert's root-to-leaf links) within
/// depth_limit(n), if there is one, and returns the index in `path` of the link it rebuilt (or
/// none_rebuilt). Under rebuild_lock; throws std::bad_alloc before any change.
template <class C>
std::size_t rebalance_locked(C& c, std::span<typename C::link* const> path, std::size_t n) {
  const auto& lay = c.layout;
  // The path is still linked iff each link lies in the node its predecessor holds (only rebuilds
  // replace branches, and they are serialised by rebuild_lock). The nodes are not freed: the
  // caller's read guard is still held.
  if (path.empty() || path.front() != c.root) return none_rebuilt;
  std::vector<const node*> nodes(path.size());
  for (std::size_t i = 0; i < path.size(); ++i) {
    nodes[i] = path[i]->child.load(std::memory_order_acquire);  // [child.read]
    if (i + 1 < path.size()) {
      bool linked = false;
      for (std::size_t j = 0; j < arity(nodes[i]); ++j)
        linked = linked || lay.link_of(nodes[i], j) == path[i + 1];
      if (!linked) return none_rebuilt;
    }
  }
  const std::size_t limit = depth_limit<C::leaf_size>(n);
  std::size_t total = count_below(c, nodes.back());
  for (std::size_t i = path.size() - 1; i-- > 0;) {
    for (std::size_t j = 0; j < arity(nodes[i]); ++j)
      if (lay.link_of(nodes[i], j) != path[i + 1])  // [child.read]
        total += count_below(c, lay.link_of(nodes[i], j)->child.load(std::memory_order_acquire));
    const std::size_t height = path.size() - 1 - i;
    const std::size_t balanced = log2_ceil(total / built_fill<C::leaf_size> + 1) + 1;
    if (height > 2 * balanced && i + balanced <= limit) {
      rebuild(c, *path[i]);
      return i;
    }
  }
  return none_rebuilt;
}

/// One pass below path.back(), the caller holding rebuild_lock and a read guard: for every leaf
/// deeper than depth_limit(n), the rebalance an insert landing there runs. Returns the index in
/// `path` of a link it rebuilt (the caller unwinds to that link's parent), or none_rebuilt.
template <class C>
std::size_t rebalance_deep(C& c, std::vector<typename C::link*>& path, std::size_t n) {
  const node* at = path.back()->child.load(std::memory_order_acquire);  // [child.read]
  if (c.layout.kind(at) == node_kind::leaf)
    return path.size() > depth_limit<C::leaf_size>(n) ? rebalance_locked(c, path, n) : none_rebuilt;
  for (std::size_t i = 0; i < arity(at); ++i) {
    path.push_back(c.layout.link_of(at, i));
    const std::size_t rebuilt = rebalance_deep(c, path, n);
    path.pop_back();
    if (rebuilt < path.size()) return rebuilt;  // `at` was replaced: its other children are gone
  }
  return none_rebuilt;
}

/// [rebalance.pending] Invariant: every insert that lands deeper than depth_limit(n) has its
/// rebalance run, by itself or, if it found rebuild_lock held, by a later holder of the lock
/// (a sorted stream may never reach that leaf again). Such an insert stores n in deep_pending,
/// and every thread that releases rebuild_lock or fails to take it then calls settle_pending:
/// the seq_cst fences make either the releaser see the store or the insert's try-lock see the
/// release, so one of them takes the lock and rebalances every leaf deeper than the limit.
/// Never waits, never throws. The caller holds a read guard and not rebuild_lock.
template <class C>
void settle_pending(C& c) noexcept {
  for (;;) {
    C::lock_atomics::fence(std::memory_order_seq_cst);  // [rebalance.pending]
    if (c.deep_pending.load(std::memory_order_relaxed) == 0) return;
    std::unique_lock one_rebuild(c.rebuild_lock, std::try_to_lock);
    if (!one_rebuild.owns_lock()) return;  // its holder settles after releasing
    // acq_rel, as the inserts' exchanges: this pass sees the leaves of every insert it settles.
    const std::size_t n = c.deep_pending.exchange(0, std::memory_order_acq_rel);
    try {
      std::vector<typename C::link*> path{c.root};
      if (n != 0) rebalance_deep(c, path, n);
    } catch (...) {  // std::bad_alloc from the path: what was rebuilt so far stays rebuilt
    }
  }
}

/// Rebalances after an insert whose path is too deep; if another rebuild runs, leaves it to that
/// rebuild's thread ([rebalance.pending]). Never throws: a rebuild only restores speed, so when
/// memory runs out the tree simply stays as it is.
template <class C>
void rebalance(C& c, std::span<typename C::link* const> path, std::size_t n) noexcept {
  {
    std::unique_lock one_rebuild(c.rebuild_lock, std::try_to_lock);
    if (!one_rebuild.owns_lock()) {
      c.deep_pending.exchange(n, std::memory_order_acq_rel);  // [rebalance.pending]
    } else {
      try {
        rebalance_locked(c, path, n);
      } catch (...) {  // std::bad_alloc from the scratch vectors; nothing was changed
      }
    }
  }
  settle_pending(c);
}

/// A survey visits the tree once every live / survey_period erases.
inline constexpr std::size_t survey_period = 4;

/// The shape of a subtree, as a survey sees it.
struct shape {
  std::size_t live = 0, leaves = 0, height = 0;  // height in nodes
};
/// Whether a subtree of several leaves has decayed: fewer than half its slots live, or more than
/// twice as tall as a balanced subtree of its live values (as rebalance judges an ancestor).
template <std::size_t LeafSize>
bool decayed(const shape& s) noexcept {
  const bool sparse = 2 * s.live < s.leaves * LeafSize;
  const bool deep = s.height > 2 * (log2_ceil(s.live / built_fill<LeafSize> + 1) + 1);
  return s.leaves > 1 && (sparse || deep);
}

/// The shape below link l (a heuristic while writers run); appends to `rebuild_at` the links of
/// the maximal decayed subtrees.
template <class C>
shape survey(const C& c, typename C::link& l, std::vector<typename C::link*>& rebuild_at) {
  const node* n = l.child.load(std::memory_order_acquire);  // [child.read]
  if (c.layout.kind(n) == node_kind::leaf) return {c.layout.live_count(n), 1, 1};
  const std::size_t below = rebuild_at.size();
  shape s;
  for (std::size_t i = 0; i < arity(n); ++i) {
    const shape t = survey(c, *c.layout.link_of(n, i), rebuild_at);
    s.live += t.live, s.leaves += t.leaves, s.height = std::max(s.height, t.height);
  }
  ++s.height;
  if (decayed<C::leaf_size>(s)) {  // this subtree replaces the decayed ones found inside it
    rebuild_at.resize(below);
    rebuild_at.push_back(&l);
  }
  return s;
}

/// Counts `count` completed erases; once enough have accumulated since the last survey (and no
/// rebuild runs), surveys the tree and rebuilds its decayed subtrees; returns whether it surveyed
/// (the caller then calls collect_rebuilt once it has left its read guard, which it holds here).
/// Never throws: a survey only restores speed and memory.
template <class C>
bool note_erased(C& c, std::size_t count, std::size_t live) noexcept {
  // [survey.count] relaxed: a heuristic trigger; nothing is published through it, and an
  // increment lost to the reset below only delays the next survey.
  const std::size_t since =
      c.erased_since_survey.fetch_add(count, std::memory_order_relaxed) + count;
  if (since < std::max(live / survey_period, 4 * C::leaf_size)) return false;
  std::unique_lock one_rebuild(c.rebuild_lock, std::try_to_lock);
  if (!one_rebuild.owns_lock()) return false;
  c.erased_since_survey.store(0, std::memory_order_relaxed);  // [survey.count]
  try {
    std::vector<typename C::link*> rebuild_at;
    survey(c, *c.root, rebuild_at);
    // Disjoint subtrees; their links lie in branches that only a rebuild could replace, and this
    // thread holds rebuild_lock.
    for (auto* l : rebuild_at) rebuild(c, *l);
  } catch (...) {  // std::bad_alloc from the list; what was rebuilt so far stays rebuilt
  }
  one_rebuild.unlock();
  settle_pending(c);  // [rebalance.pending]
  return true;
}

/// After a survey, outside the read guard: frees the rebuilt subtrees' old nodes. A query inside
/// the tree at that moment holds back collect()'s second attempt, so it tries again up to
/// `collect_tries` times, yielding in between for that query to leave. A bounded number of steps:
/// it never waits for another thread.
template <class C>
void collect_rebuilt(C& c) noexcept {
  static constexpr int collect_tries = 4;
  c.reclaimer.collect();
  for (int i = 0; i < collect_tries && c.reclaimer.pending() != 0; ++i) {
    std::this_thread::yield();
    c.reclaimer.collect();
  }
}

}  // namespace cknn::detail::kd
