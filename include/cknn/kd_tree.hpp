#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/kd_tree.hpp -- the concurrent batched kd-tree (the paper's Algorithms 1-4).
//
// A kd-tree whose leaves batch up to LeafSize values and split at the median of the axis of
// largest weighted extent when full; SO(3) axes split first into four volumes, then by planes
// through the origin. Every subtree has the tight region of the keys below it, grown by inserts
// and kept in the *link* that points to it (so a query bounds both children of a branch from the
// branch itself, one cache line, without touching them), and queries prune a subtree when the
// region's lower bound cannot beat the results so far.
//
// Thread contract (Policy = concurrent, the default):
//   - insert, erase (one value or a range), erase_if, nearest, within, for_each, size and empty
//     may all overlap, from any threads.
//   - insert(range, threads) into an empty tree builds a balanced tree off to the side and
//     publishes it with one release store while it holds the empty root leaf's lock: all its
//     values become visible at once ([bulk.publish]); if another writer got there first it
//     inserts them one by one. nearest(q, k, [radius,] out, eps) with eps > 0 is approximate
//     (the i-th result within (1 + eps) of the true i-th distance) and as wait-free as exact.
//   - Queries are wait-free: no lock, no retry loop; entering and leaving the reclamation phase
//     (detail/reclaim.hpp) is a fixed handful of atomic operations. An insert or erase waits
//     while another writer holds the leaf it needs (a per-leaf spin lock; rare, paper Lemma 4),
//     while a rebuild of a too-deep subtree (sorted input) or of one that erases left sparse holds
//     that subtree's leaves, and (an insert whose split, or an erase whose compaction, retires a
//     leaf) while another thread holds the reclaimer's lock; the insert that lands too deep, or
//     the erase that finds the tree sparse, performs the rebuild itself. erase_if also waits for
//     a running rebuild to finish.
//   - Visibility: once insert(v) has returned in thread A, every query that happens after that
//     return (e.g. after A published it with a release store that B acquired) can find v; a value
//     a query has found, every later query of the same thread finds (Lemma 3). A query never
//     returns a value that was not inserted, and every distance it returns is exact.
//   - size() counts completed inserts minus completed erases; during concurrent inserts it may
//     briefly lag what queries can already see.
//   - clear(), assignment and destruction are never thread-safe.
//   - Memory: a leaf replaced by a split or a compaction is retired, not freed at once, because
//     readers may still be inside it; it is freed once every operation that could have reached it
//     has finished (detail/reclaim.hpp), so memory stays within a few hundred leaves of the
//     single-thread tree while operations come and go. One that stays inside the tree (a preempted query, a slow
//     for_each callback) holds back the freeing of every node retired after it entered, until it
//     returns (docs/concurrency.md, section 4).
// Policy = locked takes a std::shared_mutex (exclusive for insert, shared for queries); Policy =
// single_thread synchronises nothing. Both free replaced leaves at once.
//
//   cknn::kd_tree<std::tuple<Eigen::Vector3d, Eigen::Quaterniond>, cknn::se3<>> tree{{1.0, 100.0}};
//   tree.insert({p, q});                 // from any thread
//   auto best = tree.nearest({p2, q2});  // std::optional<neighbor<...>>
#include <algorithm>
#include <array>
#include <bit>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <ranges>
#include <shared_mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "detail/node_store.hpp"
#include "detail/parallel.hpp"
#include "detail/rebuild.hpp"
#include "detail/same_value.hpp"
#include "detail/results.hpp"
#include "detail/sync.hpp"
#include "neighbor.hpp"
#include "policy.hpp"
#include "space.hpp"

namespace cknn {
/// Shape of a tree, for tests and benchmarks (taken while no insert runs).
struct tree_stats {
  std::size_t values = 0;          ///< stored values
  std::size_t erased_slots = 0;    ///< slots of reachable leaves whose value was erased (queries skip them)
  std::size_t leaves = 0;          ///< reachable leaves
  std::size_t branches = 0;        ///< reachable binary and volume branches
  std::size_t retired_leaves = 0;  ///< replaced leaves kept for concurrent readers
  std::size_t depth = 0;           ///< longest root-to-leaf path, in nodes
  std::size_t bytes = 0;           ///< node memory, retired leaves included
  double mean_leaf_fill = 0;       ///< values per reachable leaf / LeafSize
  std::size_t lock_waits = 0;      ///< inserts that found their leaf locked at least once (Lemma 4)
  std::size_t rebuilds = 0;        ///< subtrees rebuilt: inserts landed too deep, or erases left them sparse
};

/// Values per leaf unless a tree says otherwise. The paper used 8; 32 measured fastest in the
/// planner-like loop (insert, 1-nearest, k-nearest) on R^3, SO(3) and SE(3) alike (docs/benchmarks.md):
/// a leaf scan rejects most keys from a few differences, which costs less than bounding more,
/// smaller regions.
inline constexpr std::size_t default_leaf_size = 32;

template <class T, class Space, class KeyOf = std::identity, class Policy = concurrent,
          std::size_t LeafSize = default_leaf_size>
class kd_tree : private detail::subtree_builder<T, Space, Policy, LeafSize> {
  static_assert(std::is_copy_constructible_v<T>, "cknn: stored values must be copyable");
  static_assert(std::is_invocable_v<const KeyOf&, const T&>,
                "cknn: KeyOf must be callable on a const T& and return the key");

  // The node store (detail/node_store.hpp) and the subtree builder (detail/rebuild.hpp).
  using builder = detail::subtree_builder<T, Space, Policy, LeafSize>;
  using store = typename builder::store;
  using typename store::traits;
  using typename store::scalar;
  template <class X>
  using cell = typename store::template cell<X>;
  using typename store::node;
  using typename store::link;
  using typename store::node_kind;
  using typename store::leaf_body;
  using typename store::branch_body;
  using typename store::read_guard;
  using typename store::context_t;
  using store::append;
  using store::arity;
  using store::as_branch;
  using store::as_leaf;
  using store::as_volume;
  using store::erased;
  using store::free_link_block;
  using store::free_subtree;
  using store::grow;
  using store::key_at;
  using store::keys;
  using store::layout_;
  using store::link_of;
  using store::live_count;
  using store::make_branch;
  using store::make_leaf;
  using store::make_root_link;
  using store::make_volume;
  using store::free_node;
  using store::reclaimer_;
  using store::region;
  using store::retire;
  using store::space_;
  using store::values;
  using builder::depth_limit;
  using builder::rebalance;
  using builder::rebuilds_;
  using builder::note_erased;
  using builder::erased_since_tighten_;
  using builder::rebuild_lock_;

 public:
  using value_type = T;
  using space_type = Space;
  using key_type = typename Space::key_type;
  using distance_type = typename Space::distance_type;
  using neighbor_type = neighbor<T, distance_type>;
  static constexpr std::size_t leaf_size = LeafSize;

  /// Throws: whatever Space's and KeyOf's copy constructors throw; std::bad_alloc.
  explicit kd_tree(Space space = {}, KeyOf key_of = {})
      : builder(std::move(space)), key_of_(std::move(key_of)) {
    root_ = make_root_link();  // before any sharing
  }
  kd_tree(const kd_tree&) = delete;
  kd_tree& operator=(const kd_tree&) = delete;
  /// Takes other's values; other is left empty and usable. Neither tree may be in use by another
  /// thread. Throws: std::bad_alloc (other's new empty root); both trees are then unchanged.
  kd_tree(kd_tree&& other) : builder(other.space_), key_of_(other.key_of_) {
    root_ = make_root_link();
    other.reclaimer_.drain();  // its retired nodes were freed through other; none may remain
    swap_contents(other);
  }
  /// Replaces this tree's values by other's; other is left empty. Neither tree may be in use by
  /// another thread. Throws: std::bad_alloc; both trees are then unchanged.
  kd_tree& operator=(kd_tree&& other) {
    if (this != &other) {
      kd_tree taken(std::move(other));
      reclaimer_.drain();
      swap_contents(taken);  // taken now holds the old values and frees them
    }
    return *this;
  }
  ~kd_tree() {
    reclaimer_.drain();
    free_subtree(root_->child.load(std::memory_order_relaxed));  // teardown: not shared
    free_link_block(root_);
  }

  /// Inserts a copy of value. Thread-safe under concurrent and locked.
  /// Throws: std::invalid_argument if value's key is invalid for the space (non-finite, wrong
  /// size, non-unit quaternion); the tree is unchanged. std::bad_alloc; the tree holds the same
  /// values (regions on value's path may have grown, which only loosens bounds).
  void insert(const T& value) {
    detail::scratch<scalar> flat(layout_.dim), rp(layout_.rp);
    space_.encode(std::invoke(key_of_, value), flat.data());  // validates: throws before any change
    space_.to_region_point(flat.data(), rp.data());
    insert_prepared(value, flat.data(), rp.data());
  }

  /// Inserts a copy of every value of `items` (a sized range of T), on up to `threads` threads
  /// (0: every hardware thread). Into an empty tree it builds a balanced tree (each split at the
  /// leaf boundary nearest the median: every leaf but one full) and publishes it with one store,
  /// where every value becomes visible at once; into a non-empty tree (or one that another insert
  /// reaches first) it inserts the values one by one, from `threads` threads under concurrent.
  /// Thread-safe under concurrent and locked, like insert.
  /// Throws: std::invalid_argument if any key is invalid (checked before any change: the tree is
  /// unchanged); std::bad_alloc or std::system_error (a thread that could not start): the tree
  /// then holds some of the values (none if it was empty).
  template <std::ranges::input_range R>
    requires std::ranges::sized_range<R> && std::convertible_to<std::ranges::range_reference_t<R>, const T&> &&
             (!std::convertible_to<R, const T&>)
  void insert(R&& items, std::size_t threads = 1) {
    const std::size_t n = static_cast<std::size_t>(std::ranges::size(items));
    if (n == 0) return;
    std::vector<T> copied;  // only when the range is not already an array of T
    const T* v;
    if constexpr (std::ranges::contiguous_range<R> && std::is_same_v<std::ranges::range_value_t<R>, T>) {
      v = std::ranges::data(items);
    } else {
      copied.reserve(n);
      for (auto&& x : items) copied.emplace_back(x);
      v = copied.data();
    }
    // Not zero-filled: every element is written below before it is read.
    const auto flat_store = std::make_unique_for_overwrite<scalar[]>(n * layout_.dim);
    const auto rps_store = std::make_unique_for_overwrite<scalar[]>(n * layout_.rp);
    scalar* const flat = flat_store.get();
    scalar* const rps = rps_store.get();
    detail::parallel_chunks(threads, n, 4096, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        space_.encode(std::invoke(key_of_, v[i]), flat + i * layout_.dim);  // validates
        space_.to_region_point(flat + i * layout_.dim, rps + i * layout_.rp);
      }
    });
    if (n <= std::numeric_limits<std::uint32_t>::max() && looks_empty()) {
      const typename builder::value_input in{v, flat, rps};
      node* fresh = builder::build_all(in, n, root_->context, nullptr, detail::thread_count(threads));
      if (publish_into_empty(fresh, rps, n)) return;
      free_subtree(fresh);  // never shared
    }
    auto one_by_one = [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) insert_prepared(v[i], flat + i * layout_.dim, rps + i * layout_.rp);
    };
    if constexpr (std::is_same_v<Policy, concurrent>) detail::parallel_chunks(threads, n, 1024, one_by_one);
    else one_by_one(0, n);  // locked: inserts exclude each other anyway; single_thread: one thread
  }

  /// Number of values whose insert has completed.
  /// An erase can complete before the insert of the value it removes has counted itself (the
  /// value is visible first), so the count can dip below zero for a moment: size() then says 0.
  std::size_t size() const noexcept {
    const std::size_t n = size_.load(std::memory_order_relaxed);  // [size.count]
    return n > std::numeric_limits<std::size_t>::max() / 2 ? 0 : n;
  }
  bool empty() const noexcept { return size() == 0; }
  const Space& space() const noexcept { return space_; }

  /// The nearest value, or nullopt if the tree is empty. Wait-free under concurrent.
  /// Throws: std::invalid_argument for an invalid key.
  std::optional<neighbor_type> nearest(const key_type& key) const {
    detail::scratch<scalar> q(layout_.dim);
    space_.encode(key, q.data());
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    detail::nearest_one<Space, T> set;
    search(q.data(), set);
    return set.finish(space_);
  }
  /// The k nearest values, sorted by distance, into out (cleared first; capacity reused). With
  /// eps > 0 the search is approximate: the i-th value returned is within (1 + eps) times the
  /// true i-th nearest distance (its returned distance is exact); eps = 0 is the exact search.
  /// Throws: std::invalid_argument for an invalid key or a negative or NaN eps.
  void nearest(const key_type& key, std::size_t k, std::vector<neighbor_type>& out, distance_type eps = 0) const {
    nearest(key, k, std::numeric_limits<distance_type>::infinity(), out, eps);
  }
  /// k must be an integer: `nearest(q, 0.5, out)` reads like a radius query but would ask for
  /// k = 0 and return nothing, so it does not compile (use within, or give k and a radius).
  template <std::floating_point K>
  void nearest(const key_type&, K, std::vector<neighbor_type>&) const = delete;
  template <std::floating_point K>
  void nearest(const key_type&, K, distance_type, std::vector<neighbor_type>&) const = delete;
  /// The k nearest values at distance <= radius, sorted, into out; eps as above (the radius
  /// stays exact: nothing beyond it is returned).
  /// Throws: std::invalid_argument for an invalid key, a negative or NaN radius or eps.
  void nearest(const key_type& key, std::size_t k, distance_type radius, std::vector<neighbor_type>& out,
               distance_type eps = 0) const {
    detail::check_radius(radius);
    detail::check_eps(eps);
    detail::scratch<scalar> q(layout_.dim);
    space_.encode(key, q.data());
    out.clear();
    if (k == 0) return;
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    detail::k_nearest<Space, T> set{space_, k, radius, out, eps};
    search(q.data(), set);
    set.finish();
  }
  /// Every value at distance <= radius, sorted, into out.
  /// Throws: std::invalid_argument for an invalid key or a negative or NaN radius.
  void within(const key_type& key, distance_type radius, std::vector<neighbor_type>& out) const {
    detail::check_radius(radius);
    detail::scratch<scalar> q(layout_.dim);
    space_.encode(key, q.data());
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    detail::within_radius<Space, T> set{space_, radius, out};
    search(q.data(), set);
    set.finish();
  }

  /// Removes one stored value equal to `value` -- the same stored key and, where T has an
  /// operator==, an equal value -- found through its key; returns whether there was one. Thread-safe under concurrent (beside inserts, queries and other erases) and locked.
  /// Once it has returned true, no query returns the removed value and size() counts it out; its
  /// slot is reclaimed when its leaf is compacted -- by the erase that leaves a quarter of the
  /// leaf's live count dead, which also tightens the leaf's region to the live keys, or when the
  /// leaf fills up -- or when its subtree is rebuilt: every size() / 4 erases, one erase surveys
  /// the tree and rebuilds the subtrees that erases left less than half full or too deep
  /// (detail/rebuild.hpp), so memory, depth and query time stay those of a tree of the live values.
  /// Expected cost: one descent by the splits, as an insert's, one scan of the leaf and one leaf
  /// lock; amortised, at most four values copied by compactions and a survey and rebuild share of
  /// O(log n). An erase that runs the survey waits for writers holding the leaves it rebuilds.
  /// Throws: std::invalid_argument for an invalid key (the tree is unchanged).
  bool erase(const T& value) {
    detail::scratch<scalar> q(layout_.dim), rp(layout_.rp);
    space_.encode(std::invoke(key_of_, value), q.data());
    space_.to_region_point(q.data(), rp.data());
    std::lock_guard guard(structure_lock_);
    bool surveyed = false;
    {
      const read_guard reading(reclaimer_);
      erase_result r;
      do r = erase_below(*root_, q.data(), rp.data(), value);
      while (r == erase_result::retry);  // a leaf on the way was replaced: descend again
      if (r == erase_result::absent) return false;
      size_.fetch_sub(1, std::memory_order_relaxed);  // [size.count]
      surveyed = note_erased(1, *root_, size());  // rebuilds decayed subtrees every so many erases
    }
    if (surveyed) collect_rebuilt();
    return true;
  }

  /// Removes, for each value of `items` (a sized range of T), one stored value equal to it, as
  /// erase(value) does, and returns how many it removed (a value stored twice and listed twice
  /// goes twice; one listed but absent counts nothing). Thread-safe under concurrent (beside
  /// inserts, erases and queries) and locked. Each value is removed at its own [erase.mark] (the
  /// call is not one atomic step): queries that overlap it may see some of the values removed and
  /// others not yet; once it returns, every removed value is gone, as after erase(value).
  /// Cost: as many erase(value) calls, less the waits: it descends for up to erase_batch values
  /// at once, a level of each in turn, prefetching each next node, so that the cache misses of
  /// the descents overlap instead of following one another (on a tree of 10^6 SE(3) values about
  /// half the time of single erases; no gain where the tree fits in the caches: docs/benchmarks.md).
  /// Throws: std::invalid_argument if any key is invalid (checked before any change: the tree is
  /// unchanged); std::bad_alloc before any change.
  template <std::ranges::input_range R>
    requires std::ranges::sized_range<R> && std::convertible_to<std::ranges::range_reference_t<R>, const T&> &&
             (!std::convertible_to<R, const T&>)
  std::size_t erase(R&& items) {
    const std::size_t n = static_cast<std::size_t>(std::ranges::size(items));
    if (n == 0) return 0;
    using reference = std::ranges::range_reference_t<R>;
    if constexpr (!std::is_lvalue_reference_v<reference> || !std::is_same_v<std::remove_cvref_t<reference>, T>) {
      // Elements made on the fly (a transform view) or converted: erase copies, never pointers
      // to temporaries.
      std::vector<T> copied;
      copied.reserve(n);
      for (auto&& x : items) copied.emplace_back(x);
      return erase(copied);
    } else {
      std::vector<const T*> v;
      v.reserve(n);
      for (const T& x : items) v.push_back(&x);
      return erase_pointed(v);
    }
  }

 private:
  /// The range erase over the values v points to.
  std::size_t erase_pointed(const std::vector<const T*>& v) {
    const std::size_t n = v.size();
    const auto flat_store = std::make_unique_for_overwrite<scalar[]>(n * layout_.dim);
    const auto rps_store = std::make_unique_for_overwrite<scalar[]>(n * layout_.rp);
    for (std::size_t i = 0; i < n; ++i) {
      space_.encode(std::invoke(key_of_, *v[i]), flat_store.get() + i * layout_.dim);  // validates
      space_.to_region_point(flat_store.get() + i * layout_.dim, rps_store.get() + i * layout_.rp);
    }
    std::lock_guard guard(structure_lock_);
    std::size_t removed = 0;
    for (std::size_t b = 0; b < n; b += erase_batch) {  // each batch as one erase(value) does
      bool surveyed = false;
      {
        const read_guard reading(reclaimer_);
        const std::size_t r = erase_interleaved(v.data() + b, flat_store.get() + b * layout_.dim,
                                                rps_store.get() + b * layout_.rp, std::min(erase_batch, n - b));
        size_.fetch_sub(r, std::memory_order_relaxed);  // [size.count]
        surveyed = r != 0 && note_erased(r, *root_, size());
        removed += r;
      }
      if (surveyed) collect_rebuilt();
    }
    return removed;
  }

 public:
  /// Removes every value v for which pred(v) holds, and returns how many it removed. Thread-safe
  /// under concurrent (beside inserts, erases and queries) and locked. It visits the leaves one
  /// at a time, each under its lock, and removes each value at its own [erase.mark] (it is not one
  /// atomic step): every value inserted before the call began and matching pred is removed; a
  /// value inserted concurrently escapes it if its insert reaches a leaf after erase_if has left
  /// that leaf, or is removed otherwise; values inserted after it returns are kept. Queries that
  /// overlap it may see some matching values removed and others not yet. pred is called under a
  /// leaf lock, at most once per stored value, and must not call into this tree. A rebuild (of a
  /// too-deep or decayed subtree) does not run meanwhile: erase_if waits for a running one.
  /// Cost: O(n) calls of pred, plus the survey and rebuild of what it left sparse.
  /// Throws: whatever pred throws; the values removed before it threw stay removed.
  template <class Pred>
  std::size_t erase_if(Pred pred) {
    std::lock_guard guard(structure_lock_);
    std::size_t removed = 0;
    auto account = [&] {  // under a read guard
      size_.fetch_sub(removed, std::memory_order_relaxed);  // [size.count]
      return note_erased(removed, *root_, size());
    };
    bool surveyed = false;
    {
      const read_guard reading(reclaimer_);
      try {
        std::lock_guard no_rebuild(rebuild_lock_);  // only splits replace nodes while it walks
        erase_matching(*root_, pred, removed);
      } catch (...) {
        account();
        throw;
      }
      surveyed = account();
    }
    if (surveyed) collect_rebuilt();
    return removed;
  }

  /// Calls f(const T&) once for every value in the tree. Safe beside concurrent inserts: every
  /// value inserted before the call is visited once, a concurrent one at most once.
  template <class F>
  void for_each(F&& f) const {
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    walk(root_->child.load(std::memory_order_acquire), f);  // [child.read]
  }

  /// Removes every value. Never thread-safe. Throws: std::bad_alloc (the tree is then empty).
  void clear() {
    link* fresh = make_root_link();
    reclaimer_.drain();
    free_subtree(root_->child.load(std::memory_order_relaxed));  // not shared: no order needed
    free_link_block(root_);
    root_ = fresh;
    size_.store(0, std::memory_order_relaxed);  // [size.count]; clear is never concurrent
  }

  /// Shape and memory of the tree. Not to be called beside inserts.
  tree_stats stats() const {
    tree_stats s;
    stats_of(root_->child.load(std::memory_order_acquire), 1, s);  // [child.read]; stats runs quiescent
    s.retired_leaves = reclaimer_.pending();
    s.lock_waits = lock_waits_.load(std::memory_order_relaxed);  // [stats.count]
    s.rebuilds = rebuilds_.load(std::memory_order_relaxed);  // [stats.count]
    s.bytes += s.retired_leaves * layout_.leaf_bytes;
    if (s.leaves) s.mean_leaf_fill = double(s.values) / double(s.leaves * LeafSize);
    return s;
  }

  /// Checks the tree's invariants: every region holds the keys below it, every key lies on its
  /// side of every split above it, every key below volume child v lies in volume v, leaves are
  /// within capacity and the values number size(). Not to be called beside inserts.
  /// Throws: std::logic_error describing the first violation.
  void verify() const {
    std::vector<const link*> path;
    std::size_t count = 0;
    verify_below(root_, path, count);
    if (count != size())
      throw std::logic_error("cknn::kd_tree::verify: " + std::to_string(count) +
                             " values reachable, size() is " + std::to_string(size()));
  }

 private:
  // ---- insert (Algorithms 1-3) -----------------------------------------------------------------
  /// Inserts value with stored key flat and region point rp (both validated).
  void insert_prepared(const T& value, const scalar* flat, const scalar* rp) {
    std::lock_guard guard(structure_lock_);
    const read_guard reading(reclaimer_);  // the insert reads nodes a split may replace
    std::vector<link*>& path = path_buffer();
    insert_encoded(value, flat, rp, path);
    // [size.count] relaxed: a statistic; nothing is published through it.
    const std::size_t n = size_.fetch_add(1, std::memory_order_relaxed) + 1;
    if (path.size() > depth_limit(n)) rebalance(path, root_, n);  // sorted or adversarial input
  }

  /// Whether the root is a leaf without values (a hint: inserts may be running).
  bool looks_empty() const {
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    const node* n = root_->child.load(std::memory_order_acquire);  // [child.read]
    return n->kind == node_kind::leaf && as_leaf(n).size.load(std::memory_order_acquire) == 0;  // [leaf.read]
  }

  /// Publishes `fresh`, a built subtree of the n entries with region points rps, as the whole
  /// tree if the tree is still empty: its root a leaf that holds no value and that no other writer
  /// holds. Returns false, changing nothing, otherwise. The empty leaf is locked first, so no
  /// insert can put a value into it meanwhile; it stays locked and is marked replaced, so writers
  /// waiting on it restart from the root and find `fresh`.
  bool publish_into_empty(node* fresh, const scalar* rps, std::size_t n) {
    std::lock_guard guard(structure_lock_);
    const read_guard reading(reclaimer_);
    node* old = root_->child.load(std::memory_order_acquire);  // [child.read]
    if (old->kind != node_kind::leaf) return false;
    leaf_body& leaf = as_leaf(old);
    // A leaf that can be locked has not been replaced (replaced leaves stay locked).
    if (!leaf.lock.try_lock()) return false;  // [lock.acquire]: another writer is inside
    if (leaf.size.load(std::memory_order_relaxed) != 0) {  // guarded by the lock
      leaf.lock.unlock();  // [lock.release]
      return false;
    }
    for (std::size_t e = 0; e < n; ++e) grow(*root_, rps + e * layout_.rp);  // [region.grow]
    // [bulk.publish] release: the built tree (nodes, regions, copied values) and the root region
    // grown above are complete; pairs with [child.read].
    root_->child.store(fresh, std::memory_order_release);  // LINEARIZES insert(range) into an empty tree
    // [leaf.replaced] release: a writer that acquires true restarts from the root and then loads
    // `fresh` (the store above is sequenced before this one).
    leaf.replaced.store(true, std::memory_order_release);
    retire(old);
    size_.fetch_add(n, std::memory_order_relaxed);  // [size.count]
    return true;
  }

  /// Algorithm 1. Leaves in `path` the links from the root to the leaf that took the value.
  void insert_encoded(const T& value, const scalar* flat, const scalar* rp, std::vector<link*>& path) {
    link* at_link = root_;
    path.clear();
    bool waited = false;
    // [region.grow] on every link of the path before the value is published below, so that any
    // reader that sees the value sees every region above it containing it. A link over a branch
    // grows as the descent passes it; the link over the leaf that takes the value grows under
    // that leaf's lock, because a compaction holding the lock may tighten it ([region.tighten]).
    for (;;) {
      // [child.read] acquire: pairs with [branch.publish]; a node read here is fully built.
      node* n = at_link->child.load(std::memory_order_acquire);
      if (n->kind != node_kind::leaf) {
        grow(*at_link, rp);  // [region.grow]
        path.push_back(at_link);
        const std::size_t c = n->kind == node_kind::branch ? follow(as_branch(n), rp)
                                                           : static_cast<std::size_t>(space_.volume(as_volume(n).axis, rp));
        at_link = link_of(n, c);
        continue;
      }
      leaf_body& leaf = as_leaf(n);
      if (!leaf.lock.try_lock()) {  // [lock.acquire]
        // [stats.count] relaxed: a statistic, counted once per waiting insert.
        if (!waited) waited = true, lock_waits_.fetch_add(1, std::memory_order_relaxed);
        // [leaf.replaced] acquire: pairs with the rebuild's release; the new subtree is then
        // reachable from the root, while this leaf's link inside the old one never changes.
        if (leaf.replaced.load(std::memory_order_acquire)) at_link = root_, path.clear();
        detail::cpu_relax();  // held by another insert, or replaced by a split: re-read the link
        continue;
      }
      // relaxed: guarded by the leaf lock; only the holder writes size.
      const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);
      if (m < LeafSize) {
        try {
          path.push_back(at_link);  // before the value is published: nothing may throw after it
          ::new (values(n) + m) T(value);
        } catch (...) {
          leaf.lock.unlock();
          throw;
        }
        std::copy(flat, flat + layout_.dim, key_at(n, m));
        grow(*at_link, rp);  // [region.grow], under the leaf's lock
        // [leaf.publish] release: makes values(n)[m], its key and the regions grown above visible
        // to any reader that acquires size >= m + 1; pairs with [leaf.read].
        leaf.size.store(m + 1, std::memory_order_release);  // LINEARIZES insert (case 1)
        leaf.lock.unlock();  // [lock.release]
        return;
      }
      node* replacement;
      try {
        replacement = split(n, *at_link, rp);  // a branch, or a compacted leaf if values were erased
      } catch (...) {
        leaf.lock.unlock();
        throw;
      }
      // [branch.publish] release: the new subtree (nodes, links, regions, copied values) is
      // complete before any reader or inserter can load it; pairs with [child.read].
      at_link->child.store(replacement, std::memory_order_release);  // LINEARIZES the split (case 2)
      // The old leaf stays locked forever: waiters re-read the link and follow the new branch.
      // Readers may still be inside it, so under concurrent it is retired, freed once they left.
      retire(n);
      // loop: the next iteration loads the replacement and descends into it
    }
  }

  /// Child of a binary branch for a key: by its coordinate, ties (coordinate == split) to a
  /// random side so that equal keys spread over both children instead of piling into one.
  std::size_t follow(const branch_body& b, const scalar* rp) const noexcept {
    const scalar c = space_.coordinate(b.axis, rp);
    if (c < b.split) return 0;
    if (c > b.split) return 1;
    return tie_bit();
  }
  static std::size_t tie_bit() noexcept {
    thread_local std::uint64_t state = 0x9e3779b97f4a7c15ull ^ reinterpret_cast<std::uintptr_t>(&state);
    state ^= state << 13, state ^= state >> 7, state ^= state << 17;  // xorshift64
    return static_cast<std::size_t>(state >> 63);
  }

  /// Builds the node that replaces full leaf n hanging at link `at_link` (Algorithm 3): a branch
  /// or volume node over two or four new leaves or, when some of n's values were erased, one
  /// compacted leaf (`compacted`). A split keeps the link's region, which already holds every key
  /// below. n is locked, so its values and erase marks do not change; nothing built here is shared
  /// until the caller publishes it. `incoming` is the region point of the value waiting to be inserted.
  node* split(node* n, link& at_link, const scalar* incoming) const {
    if (live_count(n) < LeafSize) return compacted(n, at_link);
    detail::scratch<scalar, LeafSize * 8> rps(LeafSize * layout_.rp);  // on the stack up to 8 scalars a key
    auto rp_of = [&](std::size_t i) { return rps.data() + i * layout_.rp; };
    for (std::uint32_t i = 0; i < LeafSize; ++i) space_.to_region_point(key_at(n, i), rp_of(i));
    // relaxed loads inside best_split: the region may grow concurrently (waiting inserts grew it
    // before they waited); any snapshot only steers the choice of axis.
    const std::size_t axis = space_.best_split(region(&at_link), at_link.context.data()).axis;
    node* b = nullptr;
    try {
      if (space_.kind_of(axis) == split_kind::volume) {
        b = make_volume(axis, at_link.context);
        for (std::size_t v = 0; v < 4; ++v) link_of(b, v)->child.store(make_leaf(), std::memory_order_relaxed);
        for (std::size_t i = 0; i < LeafSize; ++i) {
          link* l = link_of(b, static_cast<std::size_t>(space_.volume(axis, rp_of(i))));
          append(l->child.load(std::memory_order_relaxed), l, n, i, rp_of(i));  // b not yet shared
        }
        return b;
      }
      std::array<std::pair<scalar, std::uint32_t>, LeafSize> order;
      for (std::uint32_t i = 0; i < LeafSize; ++i) order[i] = {space_.coordinate(axis, rp_of(i)), i};
      // A leaf filled in sorted order (coordinates monotone in slot order, the waiting value
      // continuing the run) is the frontier of a sorted insert stream: keep it whole on one side
      // and give the other side to the stream, so frozen leaves stay full. Random data meets this
      // with probability about 2 / LeafSize!, so median splits stay the rule.
      const scalar next = space_.coordinate(axis, incoming);
      bool rising = next > order[LeafSize - 1].first, falling = next < order[LeafSize - 1].first;
      for (std::size_t i = 1; i < LeafSize; ++i)
        rising = rising && order[i - 1].first <= order[i].first, falling = falling && order[i - 1].first >= order[i].first;
      std::size_t cut;  // order[0, cut) go left, the rest right
      scalar lo, hi;    // the split lies in [lo, hi]
      if (rising || falling) {
        const scalar edge = order[LeafSize - 1].first;
        cut = rising ? LeafSize : 0;
        lo = rising ? edge : next, hi = rising ? next : edge;
      } else {  // median split: the lower half of the coordinates left, the upper half right
        cut = LeafSize / 2;
        std::nth_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(cut), order.end());
        hi = order[cut].first;
        lo = std::max_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(cut))->first;
      }
      b = make_branch(axis, std::clamp(lo + (hi - lo) / 2, lo, hi), at_link.context);  // midway
      for (std::size_t c = 0; c < 2; ++c)
        link_of(b, c)->child.store(make_leaf(), std::memory_order_relaxed);  // b not yet shared
      for (std::size_t r = 0; r < LeafSize; ++r) {
        link* l = link_of(b, r < cut ? 0 : 1);
        append(l->child.load(std::memory_order_relaxed), l, n, order[r].second, rp_of(order[r].second));
      }
      return b;
    } catch (...) {
      if (b) free_subtree(b);
      throw;
    }
  }
  /// Builds the leaf that replaces leaf n -- locked by the caller, hanging at link l, some of its
  /// values erased -- holding n's live values in slot order, and then tightens l's region to
  /// exactly those values' keys ([region.tighten]). Nothing is changed if it throws (allocation,
  /// or T's copy); the new leaf is shared once the caller publishes it ([leaf.compact] or
  /// [branch.publish]), and n stays locked forever.
  ///
  /// [region.tighten] relaxed stores, one per cell. Every writer that grows a link over a leaf
  /// holds that leaf's lock ([region.grow] in insert_encoded, publish_into_empty), and so does
  /// this one, so no growth that a published value relies on can be lost between the region
  /// computed here and the stores; a stale growth by an insert that passed l while l held a
  /// branch (before a rebuild put a leaf there) may be overwritten, but that insert finds its
  /// leaves replaced and descends again from the root. Each cell moves from its old value to the
  /// tight one, both of which hold every live key below l, so a query that reads any mix of old
  /// and new cells bounds a superset of the live keys: queries stay exact. The next holder of the
  /// new leaf's lock reads the tight cells: they are sequenced before the release store that
  /// publishes the leaf, which that holder acquired.
  node* compacted(node* n, link& l) const {
    const std::uint32_t m = as_leaf(n).size.load(std::memory_order_relaxed);  // guarded by the lock
    detail::scratch<detail::cell<scalar, false>, 64> tight(layout_.region_cells);
    detail::scratch<scalar> rp(layout_.rp);
    node* fresh = make_leaf();
    try {
      for (std::uint32_t i = 0; i < m; ++i)
        if (!erased(n, i)) append(fresh, nullptr, n, i);
    } catch (...) {
      free_node(fresh);
      throw;
    }
    context_t discarded = l.context;  // region_clear also resets a context; l keeps its own
    space_.region_clear(tight.data(), discarded.data());
    const std::uint32_t kept = as_leaf(fresh).size.load(std::memory_order_relaxed);  // not shared yet
    for (std::uint32_t i = 0; i < kept; ++i) {
      space_.to_region_point(key_at(fresh, i), rp.data());
      space_.region_grow(tight.data(), l.context.data(), rp.data());
    }
    cell<scalar>* r = region(&l);
    for (std::size_t c = 0; c < layout_.region_cells; ++c)
      r[c].store(tight.data()[c].load(std::memory_order_relaxed), std::memory_order_relaxed);  // [region.tighten]
    return fresh;
  }

  /// Whether a leaf with `dead` erased and `live` live slots is compacted now, by the erase that
  /// left it so: once a quarter of its live count (and at least max(2, LeafSize / 8)) is dead. A
  /// query then scans at most a quarter more slots than live values in any leaf past that minimum
  /// (after random churn of 2 * 10^4 values in R^3, 8% more in all), and since a leaf starts with
  /// no dead slot, a compaction copies at most four live values per erase made in that leaf
  /// since it was built.
  static constexpr bool compaction_due(std::size_t dead, std::size_t live) noexcept {
    return dead >= std::max<std::size_t>(2, LeafSize / 8) && 4 * dead >= live;
  }
  /// Replaces leaf n -- locked by the caller, hanging at link at -- by its compaction once
  /// compaction_due; returns whether it did (n then stays locked forever and is retired). Never
  /// throws: without memory for the new leaf it leaves n as it is.
  bool compact_if_due(node* n, link& at) noexcept {
    const std::uint32_t m = as_leaf(n).size.load(std::memory_order_relaxed);  // guarded by the lock
    const std::size_t live = live_count(n);
    if (!compaction_due(m - live, live)) return false;
    node* fresh;
    try {
      fresh = compacted(n, at);
    } catch (...) {  // std::bad_alloc, or T's copy: the marks alone keep the erase exact
      return false;
    }
    // [leaf.compact] release: the new leaf (copied values and keys) and the tightened region are
    // complete before any reader or writer loads it; pairs with [child.read]. The set of values
    // does not change, so this linearizes nothing; writers waiting on n see the link change and
    // move to the new leaf.
    at.child.store(fresh, std::memory_order_release);
    retire(n);
    return true;
  }

  /// Exchanges everything two quiescent trees hold (their reclaimers drained).
  void swap_contents(kd_tree& o) {
    using std::swap;
    swap(space_, o.space_);
    swap(layout_, o.layout_);
    swap(key_of_, o.key_of_);
    swap(root_, o.root_);
    // relaxed: neither tree is shared while it is moved.
    auto swap_cell = [](auto& a, auto& b) {
      const std::size_t x = a.load(std::memory_order_relaxed);
      a.store(b.load(std::memory_order_relaxed), std::memory_order_relaxed);
      b.store(x, std::memory_order_relaxed);
    };
    swap_cell(size_, o.size_);  // [size.count]
    swap_cell(lock_waits_, o.lock_waits_);  // [stats.count]
    swap_cell(rebuilds_, o.rebuilds_);  // [stats.count]
    swap_cell(erased_since_tighten_, o.erased_since_tighten_);  // [tighten.count]
  }

  static std::vector<link*>& path_buffer() {
    thread_local std::vector<link*> path;  // reused: no allocation per insert
    return path;
  }

  // ---- erase -----------------------------------------------------------------------------------
  enum class erase_result { erased, absent, retry };

  /// After a survey (outside the read guard): frees the rebuilt subtrees' old nodes. A query
  /// that is inside the tree at that moment holds back the second of collect()'s two attempts,
  /// and the next attempt would come only after 64 more retirements, which a tree under churn
  /// makes rarely (one thread querying all the time then kept several times the tree's bytes
  /// retired after sliding-window churn at 10^3 values), so it tries
  /// again up to `collect_tries` times, yielding in between for that query to leave. A bounded
  /// number of steps: it never waits for another thread.
  void collect_rebuilt() noexcept {
    static constexpr int collect_tries = 4;
    reclaimer_.collect();
    for (int i = 0; i < collect_tries && reclaimer_.pending() != 0; ++i) {
      std::this_thread::yield();
      reclaimer_.collect();
    }
  }

  /// Erases one live slot equal to (q, value) below link l; rp is q's region point. Follows the
  /// splits as insert does: a stored key lies on its side of every split above it (ties on
  /// either side, so both children are searched) and below its SO(3) volume, so the descent
  /// reads no region and reaches one leaf unless the key's coordinate equals a split.
  erase_result erase_below(link& l, const scalar* q, const scalar* rp, const T& value) {
    link* at = &l;
    node* n = at->child.load(std::memory_order_acquire);  // [child.read]
    while (n->kind != node_kind::leaf) {
      std::size_t c;
      if (!erase_step(n, rp, c)) {  // a tie: insert sent it to a random side
        const erase_result r = erase_below(*link_of(n, 0), q, rp, value);
        if (r != erase_result::absent) return r;
        c = 1;
      }
      at = link_of(n, c);
      n = at->child.load(std::memory_order_acquire);  // [child.read]
    }
    return erase_in_leaf(*at, n, q, value);
  }
  /// The child of branch or volume node n that a key with region point rp lies below, into c;
  /// false for a tie (rp's coordinate equals n's split), where it may lie below either.
  bool erase_step(const node* n, const scalar* rp, std::size_t& c) const {
    if (n->kind == node_kind::volume) {
      c = static_cast<std::size_t>(space_.volume(as_volume(n).axis, rp));
      return true;
    }
    const scalar x = space_.coordinate(as_branch(n).axis, rp);
    c = x < as_branch(n).split ? 0 : 1;
    return x != as_branch(n).split;
  }
  /// Erases one live slot equal to (q, value) in leaf n, which link `at` held when read.
  erase_result erase_in_leaf(link& at, node* n, const scalar* q, const T& value) {
    auto match = [&](std::uint32_t from, std::uint32_t m) -> std::uint32_t {
      for (std::uint32_t i = from; i < m; ++i)
        if (std::equal(q, q + layout_.dim, key_at(n, i)) && !erased(n, i) && detail::same_value(values(n)[i], value))
          return i;
      return m;
    };
    leaf_body& leaf = as_leaf(n);
    std::uint32_t m = leaf.size.load(std::memory_order_acquire);  // [leaf.read]
    std::uint32_t i = match(0, m);  // slots below m never change: only the marks may
    if (i == m) return erase_result::absent;
    // Lock the leaf so that no split copies it while a slot is marked. A replaced leaf stays
    // locked forever; the link then no longer holds it, and the caller descends again.
    while (!leaf.lock.try_lock()) {  // [lock.acquire]
      if (at.child.load(std::memory_order_acquire) != n ||  // [child.read]: split
          leaf.replaced.load(std::memory_order_acquire))    // [leaf.replaced]: rebuilt
        return erase_result::retry;
      detail::cpu_relax();
    }
    if (erased(n, i)) {  // guarded by the lock: another erase took slot i; look for another copy
      m = leaf.size.load(std::memory_order_relaxed);  // guarded by the lock
      i = match(i + 1, m);
    }
    if (i < m) {
      // [erase.mark] relaxed: queries that happen after this erase returns see it by coherence;
      // the next lock holder (a split or another erase) sees it through [lock.release].
      leaf.erased[i].store(true, std::memory_order_relaxed);  // LINEARIZES erase (each value of a range erase)
      if (compact_if_due(n, at)) return erase_result::erased;  // n stays locked
    }
    leaf.lock.unlock();  // [lock.release]
    return i < m ? erase_result::erased : erase_result::absent;
  }

  /// Values whose descents the range erase interleaves: enough misses in flight to cover a
  /// memory latency, few enough that their cursors stay in registers and L1.
  static constexpr std::size_t erase_batch = 16;
  /// Erases one stored value equal to each of v[0, m) (m <= erase_batch), whose encoded keys and
  /// region points lie at q and rp, the caller holding a read guard; returns how many it erased.
  /// Each round takes every unfinished value one node down and prefetches the node it reaches
  /// (at a leaf: the leaf's keys), so a value's next load was issued a round earlier. A tie
  /// (a coordinate equal to a split) or a leaf replaced on the way falls back to erase_below.
  std::size_t erase_interleaved(const T* const* v, const scalar* q, const scalar* rp, std::size_t m) {
    struct cursor {
      link* at;
      node* n;
      enum { descending, at_leaf, done } state;
    };
    std::array<cursor, erase_batch> cur;
    for (std::size_t j = 0; j < m; ++j) cur[j] = {root_, nullptr, cursor::descending};
    std::size_t removed = 0, left = m;
    auto finish = [&](std::size_t j, erase_result r) {
      while (r == erase_result::retry)  // a leaf on the way was replaced: descend again
        r = erase_below(*root_, q + j * layout_.dim, rp + j * layout_.rp, *v[j]);
      removed += r == erase_result::erased;
      cur[j].state = cursor::done;
      --left;
    };
    while (left != 0) {
      for (std::size_t j = 0; j < m; ++j) {
        cursor& c = cur[j];
        if (c.state == cursor::done) continue;
        // [child.read] again: another value of this batch may have compacted the leaf since the
        // last round, which under single_thread and locked frees it at once (links stay: only
        // rebuilds replace branches, and none runs while this call holds the structure lock or,
        // under concurrent, they retire what they replace through the read guard).
        c.n = c.at->child.load(std::memory_order_acquire);
        const scalar* qj = q + j * layout_.dim;
        const scalar* rpj = rp + j * layout_.rp;
        if (c.n->kind == node_kind::leaf) {
          if (c.state == cursor::at_leaf) {  // its keys were requested a round ago
            finish(j, erase_in_leaf(*c.at, c.n, qj, *v[j]));
            continue;
          }
          // [leaf.read] acquire, as erase_in_leaf's own load: the keys below this size are
          // written; only their cache lines are requested here.
          const std::uint32_t size = as_leaf(c.n).size.load(std::memory_order_acquire);
          const char* first = reinterpret_cast<const char*>(key_at(c.n, 0));
          const char* end = reinterpret_cast<const char*>(key_at(c.n, size));
          for (const char* line = first; line < end; line += detail::cache_line) detail::prefetch(line);
          c.state = cursor::at_leaf;
          continue;
        }
        c.state = cursor::descending;  // a concurrent insert may have split the leaf it had reached
        std::size_t child;
        if (!erase_step(c.n, rpj, child)) {  // a tie: both sides may hold it
          finish(j, erase_below(*c.at, qj, rpj, *v[j]));
          continue;
        }
        c.at = link_of(c.n, child);
        c.n = c.at->child.load(std::memory_order_acquire);  // [child.read]
        detail::prefetch(c.n);
      }
    }
    return removed;
  }

  /// Marks every live slot below link l whose value satisfies pred, counting them in `removed`.
  /// The caller holds rebuild_lock_, so a leaf found locked is held by a writer (which releases it
  /// without waiting) or was split or compacted, and then the link shows its replacement. A leaf
  /// it leaves a quarter dead it compacts, as erase does.
  template <class Pred>
  void erase_matching(link& l, Pred& pred, std::size_t& removed) {
    for (;;) {
      node* n = l.child.load(std::memory_order_acquire);  // [child.read]
      if (n->kind != node_kind::leaf) {
        for (std::size_t c = 0; c < arity(n); ++c) erase_matching(*link_of(n, c), pred, removed);
        return;
      }
      leaf_body& leaf = as_leaf(n);
      if (!leaf.lock.try_lock()) {  // [lock.acquire]
        detail::cpu_relax();
        continue;
      }
      const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);  // guarded by the lock
      try {
        for (std::uint32_t i = 0; i < m; ++i)
          if (!erased(n, i) && pred(std::as_const(values(n)[i]))) {
            // [erase.mark] relaxed, as in erase_below.
            leaf.erased[i].store(true, std::memory_order_relaxed);  // LINEARIZES erase_if's removal of this value
            ++removed;
          }
      } catch (...) {
        if (!compact_if_due(n, l)) leaf.lock.unlock();  // [lock.release]
        throw;
      }
      if (!compact_if_due(n, l)) leaf.lock.unlock();  // [lock.release]
      return;
    }
  }

  // ---- queries (Algorithm 4) -------------------------------------------------------------------
  /// Reduced lower bound on the distance from q to the keys below link l or, where the space can
  /// stop early (`region_rbound_capped`), some value above cap once the bound exceeds it.
  scalar bound(const link& l, const scalar* q, scalar cap) const noexcept {
    // [region.read] relaxed: a region grows, and shrinks only at [region.tighten] to a superset of
    // its live keys; every growth that a value's insert made is ordered before that value's
    // [leaf.publish]. So for every live value this query can have synchronised with, the region
    // read here already contains it; values it has not synchronised with are concurrent inserts,
    // which the query may or may not see (docs/concurrency.md, section 3).
    if constexpr (requires { space_.region_rbound_capped(region(&l), l.context.data(), q, cap); })
      return space_.region_rbound_capped(region(&l), l.context.data(), q, cap);
    else
      return space_.region_rbound(region(&l), l.context.data(), q);
  }

  template <class Set>
  void search(const scalar* q, Set& set) const {
    if (set.admits(bound(*root_, q, set.prune_cap()))) visit(root_->child.load(std::memory_order_acquire), q, set);  // [child.read]
  }

  template <class Set>
  void visit(const node* n, const scalar* q, Set& set) const {
    switch (n->kind) {
      case node_kind::leaf: {
        // [leaf.read] acquire: pairs with [leaf.publish]; slots below m are complete.
        const std::uint32_t m = as_leaf(n).size.load(std::memory_order_acquire);
        const scalar* k = keys(n);
        const T* v = values(n);
        // Only a candidate within the cap can enter the set, so only those are offered.
        scalar cap = set.cap();
        for (std::uint32_t i = 0; i < m; ++i, k += layout_.dim) {
          if (erased(n, i)) continue;
          const scalar rd = detail::reduced_distance(space_, q, k, cap);
          if (rd <= cap) set.offer(rd, v[i]), cap = set.cap();
        }
        return;
      }
      case node_kind::branch: {
        // Both children are bounded from the links inside this node; a child is only touched
        // when it is visited.
        const link* l0 = link_of(n, 0);
        const link* l1 = link_of(n, 1);
        const scalar cap = set.prune_cap();  // bounds only: distances stay capped by set.cap()
        scalar b0 = bound(*l0, q, cap), b1 = bound(*l1, q, cap);
        if (b1 < b0) std::swap(l0, l1), std::swap(b0, b1);  // nearer child first
        if (set.admits(b0)) visit(l0->child.load(std::memory_order_acquire), q, set);  // [child.read]
        // re-checked: the first child may have tightened the results
        if (set.admits(b1)) visit(l1->child.load(std::memory_order_acquire), q, set);  // [child.read]
        return;
      }
      case node_kind::volume: {
        std::array<std::pair<scalar, const link*>, 4> kids;
        const scalar cap = set.prune_cap();
        for (std::size_t v = 0; v < 4; ++v) kids[v] = {bound(*link_of(n, v), q, cap), link_of(n, v)};
        std::sort(kids.begin(), kids.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        for (const auto& [b, l] : kids)
          if (set.admits(b)) visit(l->child.load(std::memory_order_acquire), q, set);  // [child.read]
        return;
      }
    }
  }

  template <class F>
  void walk(const node* n, F& f) const {
    if (n->kind == node_kind::leaf) {
      const std::uint32_t m = as_leaf(n).size.load(std::memory_order_acquire);  // [leaf.read]
      for (std::uint32_t i = 0; i < m; ++i)
        if (!erased(n, i)) f(std::as_const(values(n)[i]));
      return;
    }
    for (std::size_t c = 0; c < arity(n); ++c) walk(link_of(n, c)->child.load(std::memory_order_acquire), f);  // [child.read]
  }

  // ---- introspection ---------------------------------------------------------------------------
  void stats_of(const node* n, std::size_t depth, tree_stats& s) const {
    s.depth = std::max(s.depth, depth);
    if (n->kind == node_kind::leaf) {
      ++s.leaves;
      const std::size_t live = live_count(n);
      s.values += live;
      s.erased_slots += as_leaf(n).size.load(std::memory_order_acquire) - live;  // [leaf.read]
      s.bytes += layout_.leaf_bytes;
      return;
    }
    ++s.branches;
    s.bytes += n->kind == node_kind::branch ? layout_.branch_bytes : layout_.volume_bytes;
    for (std::size_t c = 0; c < arity(n); ++c)
      stats_of(link_of(n, c)->child.load(std::memory_order_acquire), depth + 1, s);  // [child.read]
  }

  [[noreturn]] static void fail(const std::string& what) {
    throw std::logic_error("cknn::kd_tree::verify: " + what);
  }
  void verify_below(const link* l, std::vector<const link*>& path, std::size_t& count) const {
    path.push_back(l);
    const node* n = l->child.load(std::memory_order_acquire);  // [child.read]; verify runs quiescent
    if (n->kind == node_kind::leaf) {
      const std::uint32_t m = as_leaf(n).size.load(std::memory_order_acquire);  // [leaf.read]
      if (m > LeafSize) fail("leaf holds " + std::to_string(m) + " values, more than LeafSize");
      detail::scratch<scalar> rp(layout_.rp);
      for (std::uint32_t i = 0; i < m; ++i) {
        if (erased(n, i)) continue;
        space_.to_region_point(key_at(n, i), rp.data());
        for (std::size_t d = 0; d < path.size(); ++d) {
          const link* a = path[d];
          if (!space_.region_contains(region(a), a->context.data(), rp.data()))
            fail("a key lies outside the region of its ancestor at depth " + std::to_string(d));
          if (d + 1 == path.size()) break;
          const node* above = a->child.load(std::memory_order_acquire);  // [child.read]
          const bool first = link_of(above, 0) == path[d + 1];
          if (above->kind == node_kind::branch) {
            const scalar c = space_.coordinate(as_branch(above).axis, rp.data());
            if (first ? !(c <= as_branch(above).split) : !(c >= as_branch(above).split))
              fail("a key lies on the wrong side of the split at depth " + std::to_string(d));
          } else if (link_of(above, static_cast<std::size_t>(space_.volume(as_volume(above).axis, rp.data()))) != path[d + 1]) {
            fail("a key lies below the wrong SO(3) volume at depth " + std::to_string(d));
          }
        }
      }
      count += live_count(n);
    } else {
      for (std::size_t c = 0; c < arity(n); ++c) verify_below(link_of(n, c), path, count);
    }
    path.pop_back();
  }

  [[no_unique_address]] KeyOf key_of_;
  link* root_;  // the root link (owned); its child is the root node
  alignas(detail::cache_line) cell<std::size_t> size_{0};  // [size.count]
  mutable typename traits::structure_lock structure_lock_;
  cell<std::size_t> lock_waits_{0};  // [stats.count]: inserts that waited, for stats()
};

}  // namespace cknn
