#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/insert.hpp -- inserting a value (Algorithms 1 and 2) and publishing a bulk-built
// tree into an empty one.
//
// An insert descends by the splits, growing the region of every link it passes ([region.grow])
// before the value is published below, locks the leaf it reaches, appends the value and
// publishes it with one release store of the leaf's size ([leaf.publish]); a full leaf is first
// split and replaced ([branch.publish]). A leaf locked by another writer is waited for; one that a
// rebuild replaced sends the insert back to the root. An insert that lands deeper than the depth
// limit asks kd/rebuild.hpp to rebalance.
// Thread contract: insert_one and publish_into_empty may overlap every operation but clear,
// assignment and destruction; they wait only as kd_tree.hpp's contract lists.
//
//   insert_one(c, value, flat, rp);   // flat: the encoded key, rp: its region point
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <new>
#include <shared_mutex>
#include <vector>

#include "descent.hpp"
#include "nodes.hpp"
#include "rebuild.hpp"
#include "split.hpp"

namespace cknn::detail::kd {

/// Algorithm 1: inserts value with stored key flat and region point rp (both validated). Leaves
/// in `path` the links from the root to the leaf that took the value.
template <class C>
void insert_encoded(C& c, const typename C::value_type& value, const typename C::scalar* flat,
                    const typename C::scalar* rp, typename C::insert_path& path) {
  using link = typename C::link;
  const auto& lay = c.layout;
  link* at_link = c.root;
  path.clear();
  bool waited = false;
  // [region.grow] on every link of the path before the value is published below, so that any
  // reader that sees the value sees every region above it containing it. A link over a branch
  // grows as the descent passes it; the link over the leaf that takes the value grows under
  // that leaf's lock, because a compaction holding the lock may tighten it ([region.tighten]).
  for (;;) {
    // [child.read] acquire: pairs with [branch.publish]; a node read here is fully built.
    node* n = at_link->child.load(std::memory_order_acquire);
    if (lay.kind(n) != node_kind::leaf) {
      lay.grow_box(lay.region(at_link), rp);  // [region.grow]
      path.push_back(at_link);
      at_link = lay.link_of(n, insert_child(c, n, rp));
      continue;
    }
    auto& leaf = lay.leaf(n);
    if (!leaf.lock.try_lock()) {  // [lock.acquire]
      // [stats.count] relaxed: a statistic, counted once per waiting insert.
      if (!waited) waited = true, c.lock_waits.fetch_add(1, std::memory_order_relaxed);
      // [leaf.replaced] acquire: pairs with the rebuild's release; the new subtree is then
      // reachable from the root, while this leaf's link inside the old one never changes.
      if (leaf.replaced.load(std::memory_order_acquire)) at_link = c.root, path.clear();
      C::atomics::relax();  // held by another insert, or replaced by a split: re-read the link
      continue;
    }
    // relaxed: guarded by the leaf lock; only the holder writes size.
    const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);
    if (m < C::leaf_size) {
      try {
        path.push_back(at_link);  // before the value is published: nothing may throw after it
        ::new (lay.value_slot(n, m)) typename C::value_type(value);
      } catch (...) {
        leaf.lock.unlock();
        throw;
      }
      std::copy(flat, flat + lay.dim, lay.key_slot(n, m));
      lay.grow_box(lay.region(at_link), rp);  // [region.grow], under the leaf's lock
      // [leaf.publish] release: makes slot m's value, its key and the regions grown above visible
      // to any reader that acquires size >= m + 1; pairs with [leaf.read].
      leaf.size.store(m + 1, std::memory_order_release);  // LINEARIZES insert (case 1)
      leaf.lock.unlock();                                 // [lock.release]
      return;
    }
    node* replacement;
    try {
      replacement = split(c, n, *at_link, rp);  // a branch, or a compacted leaf
    } catch (...) {
      leaf.lock.unlock();
      throw;
    }
    // [branch.publish] release: the new subtree (nodes, links, regions, copied values) is
    // complete before any reader or inserter can load it; pairs with [child.read].
    at_link->child.store(replacement, std::memory_order_release);  // LINEARIZES the split (case 2)
    // The old leaf stays locked forever: waiters re-read the link and follow the new branch.
    // Readers may still be inside it, so under concurrent it is retired, freed once they left.
    retire(c, n);
    // loop: the next iteration loads the replacement and descends into it
  }
}

/// Inserts value (encoded as flat, with region point rp), counts it, and rebalances if it landed
/// too deep (sorted or adversarial input).
template <class C>
CKNN_ALWAYS_INLINE void insert_one(C& c, const typename C::value_type& value,
                                   const typename C::scalar* flat, const typename C::scalar* rp) {
  typename C::insert_path path;
  std::lock_guard guard(c.structure_lock);
  const typename C::read_guard reading(c.reclaimer);  // the insert reads nodes a split may replace
  insert_encoded(c, value, flat, rp, path);
  // [size.count] relaxed: a statistic; nothing is published through it.
  const std::size_t n = c.size.fetch_add(1, std::memory_order_relaxed) + 1;
  if (path.size() > depth_limit<C::leaf_size>(n)) rebalance(c, path.view(), n);
}

/// Whether the root is a leaf without values (a hint: inserts may be running).
template <class C>
bool looks_empty(const C& c) {
  std::shared_lock guard(c.structure_lock);
  const typename C::read_guard reading(c.reclaimer);
  const node* n = c.root->child.load(std::memory_order_acquire);  // [child.read]
  return c.layout.kind(n) == node_kind::leaf &&
         c.layout.leaf(n).size.load(std::memory_order_acquire) == 0;  // [leaf.read]
}

/// Publishes `fresh`, a built subtree of the n entries with region points rps, as the whole tree
/// if the tree is still empty: its root a leaf that holds no value and that no other writer holds.
/// Returns false, changing nothing, otherwise. The empty leaf is locked first, so no insert can
/// put a value into it meanwhile; it stays locked and is marked replaced, so writers waiting on
/// it restart from the root and find `fresh`.
template <class C>
bool publish_into_empty(C& c, node* fresh, const typename C::scalar* rps, std::size_t n) {
  const auto& lay = c.layout;
  std::lock_guard guard(c.structure_lock);
  const typename C::read_guard reading(c.reclaimer);
  node* old = c.root->child.load(std::memory_order_acquire);  // [child.read]
  if (lay.kind(old) != node_kind::leaf) return false;
  auto& leaf = lay.leaf(old);
  // A leaf that can be locked has not been replaced (replaced leaves stay locked).
  if (!leaf.lock.try_lock()) return false;               // [lock.acquire]: a writer is inside
  if (leaf.size.load(std::memory_order_relaxed) != 0) {  // guarded by the lock
    leaf.lock.unlock();                                  // [lock.release]
    return false;
  }
  for (std::size_t e = 0; e < n; ++e) lay.grow_box(lay.region(c.root), rps + e * lay.rp());
  // [bulk.publish] release: the built tree (nodes, regions, copied values) and the root region
  // grown above are complete; pairs with [child.read].
  c.root->child.store(fresh, std::memory_order_release);  // LINEARIZES insert(range) into empty
  // [leaf.replaced] release: a writer that acquires true restarts from the root and then loads
  // `fresh` (the store above is sequenced before this one).
  leaf.replaced.store(true, std::memory_order_release);
  retire(c, old);
  c.size.fetch_add(n, std::memory_order_relaxed);  // [size.count]
  return true;
}

}  // namespace cknn::detail::kd
