#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/erase.hpp -- erasing values: one, a batch with interleaved descents, or all
// that match a predicate.
//
// An erase finds a live slot holding its value by descending as an insert does (trying both
// sides of a tie), locks the leaf, marks the slot erased ([erase.mark], its linearization point)
// and compacts the leaf once a quarter of it is dead (kd/split.hpp). Erases are counted so that,
// every so many, one of them surveys the tree and rebuilds what erases left sparse
// (kd/rebuild.hpp).
// Thread contract: every function here may overlap inserts, queries and other erases; erase_if
// excludes rebuilds while it walks (it holds rebuild_lock).
//
//   bool gone = erase_value(c, q, rp, value);   // q: the encoded key, rp: its region point
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <mutex>
#include <utility>
#include <vector>

#include "../same_value.hpp"
#include "descent.hpp"
#include "rebuild.hpp"
#include "split.hpp"

namespace cknn::detail::kd {

enum class erase_result { erased, absent, retry };

/// Erases one live slot equal to (q, value) in leaf n, which link `at` held when read.
template <class C>
erase_result erase_in_leaf(C& c, typename C::link& at, node* n, const typename C::scalar* q,
                           const typename C::value_type& value) {
  const auto& lay = c.layout;
  auto match = [&](std::uint32_t from, std::uint32_t m) -> std::uint32_t {
    for (std::uint32_t i = from; i < m; ++i)
      if (std::equal(q, q + lay.dim, lay.key_at(n, i)) && !lay.erased(n, i) &&
          same_value(lay.value_at(n, i), value))
        return i;
    return m;
  };
  auto& leaf = lay.leaf(n);
  std::uint32_t m = leaf.size.load(std::memory_order_acquire);  // [leaf.read]
  std::uint32_t i = match(0, m);  // slots below m never change: only the marks may
  if (i == m) return erase_result::absent;
  // Lock the leaf so that no split copies it while a slot is marked. A replaced leaf stays
  // locked forever; the link then no longer holds it, and the caller descends again.
  while (!leaf.lock.try_lock()) {                         // [lock.acquire]
    if (at.child.load(std::memory_order_acquire) != n ||  // [child.read]: split
        leaf.replaced.load(std::memory_order_acquire))    // [leaf.replaced]: rebuilt
      return erase_result::retry;
    C::atomics::relax();
  }
  if (lay.erased(n, i)) {  // guarded by the lock: another erase took slot i; look for another copy
    m = leaf.size.load(std::memory_order_relaxed);  // guarded by the lock
    i = match(i + 1, m);
  }
  if (i < m) {
    // [erase.mark] relaxed: queries that happen after this erase returns see it by coherence;
    // the next lock holder (a split or another erase) sees it through [lock.release].
    leaf.erased[i].store(true, std::memory_order_relaxed);  // LINEARIZES erase (each of a range)
    if (compact_if_due(c, n, at)) return erase_result::erased;  // n stays locked
  }
  leaf.lock.unlock();  // [lock.release]
  return i < m ? erase_result::erased : erase_result::absent;
}

/// Erases one live slot equal to (q, value) below link l; rp is q's region point. Follows the
/// splits as insert does: a stored key lies on its side of every split above it (ties on either
/// side, so both children are searched) and below its volume, so the descent reads no region and
/// reaches one leaf unless the key's coordinate equals a split.
template <class C>
erase_result erase_below(C& c, typename C::link& l, const typename C::scalar* q,
                         const typename C::scalar* rp, const typename C::value_type& value) {
  auto* at = &l;
  node* n = at->child.load(std::memory_order_acquire);  // [child.read]
  while (c.layout.kind(n) != node_kind::leaf) {
    std::size_t i;
    if (!stored_child(c, n, rp, i)) {  // a tie: insert sent it to a random side
      const erase_result r = erase_below(c, *c.layout.link_of(n, 0), q, rp, value);
      if (r != erase_result::absent) return r;
      i = 1;
    }
    at = c.layout.link_of(n, i);
    n = at->child.load(std::memory_order_acquire);  // [child.read]
  }
  return erase_in_leaf(c, *at, n, q, value);
}

/// Values whose descents a range erase interleaves: enough misses in flight to cover a memory
/// latency, few enough that their cursors stay in registers and L1.
inline constexpr std::size_t erase_batch = 16;

/// Erases one stored value equal to each of *v[0, m) (m <= erase_batch), whose encoded keys and
/// region points lie at q and rp, the caller holding a read guard; returns how many it erased.
/// Each round takes every unfinished value one node down and prefetches the node it reaches (at a
/// leaf: the leaf's keys), so a value's next load was issued a round earlier. A tie or a leaf
/// replaced on the way falls back to erase_below.
template <class C>
std::size_t erase_interleaved(C& c, const typename C::value_type* const* v,
                              const typename C::scalar* q, const typename C::scalar* rp,
                              std::size_t m) {
  using link = typename C::link;
  const auto& lay = c.layout;
  struct cursor {
    link* at;
    node* n;
    enum { descending, at_leaf, done } state;
  };
  std::array<cursor, erase_batch> cur;
  for (std::size_t j = 0; j < m; ++j) cur[j] = {c.root, nullptr, cursor::descending};
  std::size_t removed = 0, left = m;
  auto finish = [&](std::size_t j, erase_result r) {
    while (r == erase_result::retry)  // a leaf on the way was replaced: descend again
      r = erase_below(c, *c.root, q + j * lay.dim, rp + j * lay.rp(), *v[j]);
    removed += r == erase_result::erased;
    cur[j].state = cursor::done;
    --left;
  };
  while (left != 0) {
    for (std::size_t j = 0; j < m; ++j) {
      cursor& k = cur[j];
      if (k.state == cursor::done) continue;
      // [child.read] again: another value of this batch may have compacted the leaf since the
      // last round, which under single_thread and locked frees it at once (links stay: only
      // rebuilds replace branches, and none runs while this call holds the structure lock or,
      // under concurrent, they retire what they replace through the read guard).
      k.n = k.at->child.load(std::memory_order_acquire);
      const auto* qj = q + j * lay.dim;
      const auto* rpj = rp + j * lay.rp();
      if (lay.kind(k.n) == node_kind::leaf) {
        if (k.state == cursor::at_leaf) {  // its keys were requested a round ago
          finish(j, erase_in_leaf(c, *k.at, k.n, qj, *v[j]));
          continue;
        }
        // [leaf.read] acquire, as erase_in_leaf's own load: the keys below this size are
        // written; only their cache lines are requested here.
        const std::uint32_t size = lay.leaf(k.n).size.load(std::memory_order_acquire);
        const char* first = reinterpret_cast<const char*>(lay.key_address(k.n, 0));
        const char* end = reinterpret_cast<const char*>(lay.key_address(k.n, size));
        for (const char* line = first; line < end; line += cache_line) prefetch(line);
        k.state = cursor::at_leaf;
        continue;
      }
      k.state = cursor::descending;  // a concurrent insert may have split the leaf it had reached
      std::size_t child;
      if (!stored_child(c, k.n, rpj, child)) {  // a tie: both sides may hold it
        finish(j, erase_below(c, *k.at, qj, rpj, *v[j]));
        continue;
      }
      k.at = lay.link_of(k.n, child);
      k.n = k.at->child.load(std::memory_order_acquire);  // [child.read]
      prefetch(k.n);
    }
  }
  return removed;
}

/// Marks every live slot below link l whose value satisfies pred, counting them in `removed`.
/// The caller holds rebuild_lock, so a leaf found locked is held by a writer (which releases it
/// without waiting) or was split or compacted, and then the link shows its replacement. A leaf it
/// leaves a quarter dead it compacts, as erase does.
template <class C, class Pred>
void erase_matching(C& c, typename C::link& l, Pred& pred, std::size_t& removed) {
  const auto& lay = c.layout;
  for (;;) {
    node* n = l.child.load(std::memory_order_acquire);  // [child.read]
    if (lay.kind(n) != node_kind::leaf) {
      for (std::size_t i = 0; i < arity(n); ++i)
        erase_matching(c, *lay.link_of(n, i), pred, removed);
      return;
    }
    auto& leaf = lay.leaf(n);
    if (!leaf.lock.try_lock()) {  // [lock.acquire]
      C::atomics::relax();
      continue;
    }
    const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);  // guarded by the lock
    try {
      for (std::uint32_t i = 0; i < m; ++i)
        if (!lay.erased(n, i) && pred(lay.value_at(n, i))) {
          // [erase.mark] relaxed, as in erase_in_leaf.
          leaf.erased[i].store(true, std::memory_order_relaxed);  // LINEARIZES erase_if of it
          ++removed;
        }
    } catch (...) {
      if (!compact_if_due(c, n, l)) leaf.lock.unlock();  // [lock.release]
      throw;
    }
    if (!compact_if_due(c, n, l)) leaf.lock.unlock();  // [lock.release]
    return;
  }
}

/// erase(value): value's encoded key q and region point rp are validated.
template <class C>
bool erase_value(C& c, const typename C::scalar* q, const typename C::scalar* rp,
                 const typename C::value_type& value) {
  std::lock_guard guard(c.structure_lock);
  bool surveyed = false;
  {
    const typename C::read_guard reading(c.reclaimer);
    erase_result r;
    do r = erase_below(c, *c.root, q, rp, value);
    while (r == erase_result::retry);  // a leaf on the way was replaced: descend again
    if (r == erase_result::absent) return false;
    c.size.fetch_sub(1, std::memory_order_relaxed);  // [size.count]
    surveyed = note_erased(c, 1, c.live());  // rebuilds decayed subtrees every so many erases
  }
  if (surveyed) collect_rebuilt(c);
  return true;
}

/// erase(range): one stored value equal to each *v[i], whose encoded keys and region points lie
/// at flat and rps (validated); returns how many it removed.
template <class C>
std::size_t erase_values(C& c, const std::vector<const typename C::value_type*>& v,
                         const typename C::scalar* flat, const typename C::scalar* rps) {
  const std::size_t n = v.size();
  std::lock_guard guard(c.structure_lock);
  std::size_t removed = 0;
  for (std::size_t b = 0; b < n; b += erase_batch) {  // each batch as one erase(value) does
    bool surveyed = false;
    {
      const typename C::read_guard reading(c.reclaimer);
      const std::size_t r =
          erase_interleaved(c, v.data() + b, flat + b * c.layout.dim, rps + b * c.layout.rp(),
                            std::min(erase_batch, n - b));
      c.size.fetch_sub(r, std::memory_order_relaxed);  // [size.count]
      surveyed = r != 0 && note_erased(c, r, c.live());
      removed += r;
    }
    if (surveyed) collect_rebuilt(c);
  }
  return removed;
}

/// erase_if(pred): removes every value that satisfies pred; returns how many.
template <class C, class Pred>
std::size_t erase_all_matching(C& c, Pred& pred) {
  std::lock_guard guard(c.structure_lock);
  std::size_t removed = 0;
  auto account = [&] {  // under a read guard, rebuild_lock released
    settle_pending(c);  // [rebalance.pending]: inserts that found the lock held while it walked
    c.size.fetch_sub(removed, std::memory_order_relaxed);  // [size.count]
    return note_erased(c, removed, c.live());
  };
  bool surveyed = false;
  {
    const typename C::read_guard reading(c.reclaimer);
    try {
      std::lock_guard no_rebuild(c.rebuild_lock);  // only splits replace nodes while it walks
      erase_matching(c, *c.root, pred, removed);
    } catch (...) {
      account();
      throw;
    }
    surveyed = account();
  }
  if (surveyed) collect_rebuilt(c);
  return removed;
}

}  // namespace cknn::detail::kd
