#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/kd_tree.hpp -- the concurrent batched kd-tree (the paper's Algorithms 1-4).
//
// A kd-tree whose leaves batch up to LeafSize values and split at the median of the axis of
// largest weighted extent when full; SO(3) axes split first into four volumes, then by planes
// through the origin. Every subtree has the tight region of the keys below it, grown by inserts
// and kept in the *link* that points to it (so a query bounds both children of a branch from the
// branch itself, without touching them), and queries prune a subtree when the region's lower
// bound cannot beat the results so far. The algorithms live in detail/kd/, one file each.
//
// Thread contract (Policy = concurrent, the default):
//   - insert, erase (one value or a range), erase_if, nearest, within, for_each, size and empty
//     may all overlap, from any threads.
//   - Queries are wait-free: no lock, no retry loop; entering and leaving the reclamation phase
//     (detail/reclaim.hpp) is a fixed handful of atomic operations.
//   - An insert or erase waits only (a) while another writer holds the leaf it needs (a per-leaf
//     spin lock; rare, paper Lemma 4); (b) while a rebuild holds that leaf: a rebuild of a
//     too-deep subtree (sorted input) or of one that erases left sparse, which the insert that
//     lands too deep, or the erase that finds the tree sparse, performs itself (one that finds
//     another rebuild running leaves its own to that rebuild's thread); (c) when its split
//     or compaction retires a node, while another thread holds the reclaimer's lock. erase_if also
//     waits for a running rebuild to finish.
//   - insert(range, threads) into an empty tree builds a balanced tree off to the side and
//     publishes it with one release store ([bulk.publish]): all its values become visible at
//     once; if another writer got there first it inserts them one by one.
//   - Visibility: once insert(v) has returned in thread A, every query that happens after that
//     return (e.g. after A published it with a release store that B acquired) can find v; a value
//     a query has found, every later query of the same thread finds (Lemma 3). A query never
//     returns a value that was not inserted, and every distance it returns is exact.
//   - size() counts completed inserts minus completed erases; during concurrent inserts it may
//     briefly lag what queries can already see.
//   - clear(), assignment and destruction are never thread-safe.
//   - Memory: a node replaced by a split, a compaction or a rebuild is retired, not freed at once,
//     because readers may still be inside it; it is freed once every operation that could have
//     reached it has finished, so memory stays within a few hundred leaves of the single-thread
//     tree. An operation that stays inside the tree (a preempted query, a slow for_each callback)
//     holds back the freeing of every node retired after it entered (docs/concurrency.md).
// Policy = locked takes a std::shared_mutex (exclusive for writers, shared for queries); Policy =
// single_thread synchronises nothing. Both free replaced nodes at once. cknn/inspect.hpp has
// stats() and verify() for tests and debugging.
//
//   cknn::kd_tree<std::tuple<Eigen::Vector3d, Eigen::Quaterniond>, cknn::se3<>> tree{{1.0, 100.0}};
//   tree.insert({p, q});                 // from any thread
//   auto best = tree.nearest({p2, q2});  // std::optional<neighbor<...>>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <ranges>
#include <shared_mutex>
#include <type_traits>
#include <utility>
#include <vector>

#include "detail/kd/build.hpp"
#include "detail/kd/core.hpp"
#include "detail/kd/erase.hpp"
#include "detail/kd/insert.hpp"
#include "detail/kd/search.hpp"
#include "detail/parallel.hpp"
#include "detail/results.hpp"
#include "detail/scratch.hpp"
#include "neighbor.hpp"
#include "policy.hpp"
#include "space.hpp"

namespace cknn {

/// Values per leaf unless a tree says otherwise (docs/design.md gives the measurements behind it).
inline constexpr std::size_t default_leaf_size = 32;

namespace detail::kd {
struct access;
}

template <class T, class Space, class KeyOf = std::identity, class Policy = concurrent,
          std::size_t LeafSize = default_leaf_size>
class kd_tree {
  static_assert(std::is_copy_constructible_v<T>, "cknn: stored values must be copyable");
  static_assert(std::is_invocable_v<const KeyOf&, const T&>,
                "cknn: KeyOf must be callable on a const T& and return the key");

 public:
  using value_type = T;
  using space_type = Space;
  using key_of_type = KeyOf;
  using key_type = typename Space::key_type;
  using distance_type = typename Space::distance_type;
  using neighbor_type = neighbor<T, distance_type>;
  static constexpr std::size_t leaf_size = LeafSize;

  /// Throws: whatever Space's and KeyOf's copy constructors throw; std::bad_alloc.
  explicit kd_tree(Space space = {}, KeyOf key_of = {})
      : core_(std::move(space)), key_of_(std::move(key_of)) {
    core_.root = detail::kd::make_root_link(core_);  // before any sharing
  }
  kd_tree(const kd_tree&) = delete;
  kd_tree& operator=(const kd_tree&) = delete;
  /// Takes other's values; other is left empty and usable. Neither tree may be in use by another
  /// thread. Throws: std::bad_alloc (other's new empty root); both trees are then unchanged.
  kd_tree(kd_tree&& other) : core_(other.core_.space), key_of_(other.key_of_) {
    core_.root = detail::kd::make_root_link(core_);
    other.core_.reclaimer.drain();  // its retired nodes were freed through other; none may remain
    swap_contents(other);
  }
  /// Replaces this tree's values by other's; other is left empty. Neither tree may be in use by
  /// another thread. Throws: std::bad_alloc; both trees are then unchanged.
  kd_tree& operator=(kd_tree&& other) {
    if (this != &other) {
      kd_tree taken(std::move(other));
      core_.reclaimer.drain();
      swap_contents(taken);  // taken now holds the old values and frees them
    }
    return *this;
  }
  ~kd_tree() { free_all(); }

  /// Inserts a copy of value. Thread-safe under concurrent and locked.
  /// Throws: std::invalid_argument if value's key is invalid for the space (non-finite, wrong
  /// size, non-unit quaternion); the tree is unchanged. std::bad_alloc; the tree holds the same
  /// values (regions on value's path may have grown, which only loosens bounds).
  void insert(const T& value) {
    detail::scratch<scalar> flat(core_.layout.dim), rp(core_.layout.rp());
    encode(value, flat.data(), rp.data());  // validates: throws before any change
    detail::kd::insert_one(core_, value, flat.data(), rp.data());
  }

  /// Inserts a copy of every value of `items` (a sized range of T), on up to `threads` threads
  /// (0: every hardware thread). Into an empty tree it builds a balanced tree (every leaf but one
  /// full) and publishes it with one store, where every value becomes visible at once; into a
  /// non-empty tree (or one that another insert reaches first) it inserts the values one by one,
  /// from `threads` threads under concurrent. Thread-safe under concurrent and locked.
  /// Throws: std::invalid_argument if any key is invalid (checked before any change: the tree is
  /// unchanged); std::bad_alloc or std::system_error (a thread that could not start): the tree
  /// then holds some of the values (none if it was empty).
  template <std::ranges::input_range R>
  requires std::ranges::sized_range<R> && std::convertible_to < std::ranges::range_reference_t<R>,
  const T& > &&(!std::convertible_to<R, const T&>)void insert(R&& items, std::size_t threads = 1) {
    const std::size_t n = static_cast<std::size_t>(std::ranges::size(items));
    if (n == 0) return;
    std::vector<T> copied;  // only when the range is not already an array of T
    const T* v;
    if constexpr (std::ranges::contiguous_range<R> &&
                  std::is_same_v<std::ranges::range_value_t<R>, T>) {
      v = std::ranges::data(items);
    } else {
      copied.reserve(n);
      for (auto&& x : items) copied.emplace_back(x);
      v = copied.data();
    }
    const std::size_t dim = core_.layout.dim, rpn = core_.layout.rp();
    // Not zero-filled: every element is written below before it is read.
    const auto flat_store = std::make_unique_for_overwrite<scalar[]>(n * dim);
    const auto rps_store = std::make_unique_for_overwrite<scalar[]>(n * rpn);
    scalar* const flat = flat_store.get();
    scalar* const rps = rps_store.get();
    detail::parallel_chunks(threads, n, 4096, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) encode(v[i], flat + i * dim, rps + i * rpn);  // validates
    });
    if (n <= std::numeric_limits<std::uint32_t>::max() && detail::kd::looks_empty(core_)) {
      const detail::kd::value_input<core_type> in{v, flat, rps};
      detail::kd::node* fresh = detail::kd::build_all(
          core_, in, n, core_.layout.context(*core_.root), nullptr, detail::thread_count(threads));
      if (detail::kd::publish_into_empty(core_, fresh, rps, n)) return;
      detail::kd::free_subtree(core_.layout, fresh);  // never shared
    }
    auto one_by_one = [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i)
        detail::kd::insert_one(core_, v[i], flat + i * dim, rps + i * rpn);
    };
    if constexpr (std::is_same_v<Policy, concurrent>)
      detail::parallel_chunks(threads, n, 1024, one_by_one);
    else
      one_by_one(0, n);  // locked: inserts exclude each other anyway; single_thread: one thread
  }

  /// Number of values whose insert has completed, less those whose erase has (never below 0).
  std::size_t size() const noexcept { return core_.live(); }
  bool empty() const noexcept { return size() == 0; }
  const Space& space() const noexcept { return core_.space; }

  /// The nearest value, or nullopt if the tree is empty. Wait-free under concurrent.
  /// Throws: std::invalid_argument for an invalid key.
  std::optional<neighbor_type> nearest(const key_type& key) const {
    detail::scratch<scalar> q(core_.layout.dim);
    core_.space.encode(key, q.data());
    std::shared_lock guard(core_.structure_lock);
    const read_guard reading(core_.reclaimer);
    detail::nearest_one<Space, T> set;
    detail::kd::search(core_, q.data(), set);
    return set.finish(core_.space);
  }
  /// The k nearest values, sorted by distance, into out (cleared first; capacity reused). With
  /// eps > 0 the search is approximate: the i-th value returned is within (1 + eps) times the
  /// true i-th nearest distance (its returned distance is exact); eps = 0 is the exact search.
  /// Throws: std::invalid_argument for an invalid key or a negative or NaN eps.
  void nearest(const key_type& key, std::size_t k, std::vector<neighbor_type>& out,
               distance_type eps = 0) const {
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
  void nearest(const key_type& key, std::size_t k, distance_type radius,
               std::vector<neighbor_type>& out, distance_type eps = 0) const {
    detail::check_radius(radius);
    detail::check_eps(eps);
    detail::scratch<scalar> q(core_.layout.dim);
    core_.space.encode(key, q.data());
    out.clear();
    if (k == 0) return;
    std::shared_lock guard(core_.structure_lock);
    const read_guard reading(core_.reclaimer);
    detail::k_nearest<Space, T> set{core_.space, k, radius, out, eps};
    detail::kd::search(core_, q.data(), set);
    set.finish();
  }
  /// Every value at distance <= radius, sorted, into out.
  /// Throws: std::invalid_argument for an invalid key or a negative or NaN radius.
  void within(const key_type& key, distance_type radius, std::vector<neighbor_type>& out) const {
    detail::check_radius(radius);
    detail::scratch<scalar> q(core_.layout.dim);
    core_.space.encode(key, q.data());
    std::shared_lock guard(core_.structure_lock);
    const read_guard reading(core_.reclaimer);
    detail::within_radius<Space, T> set{core_.space, radius, out};
    detail::kd::search(core_, q.data(), set);
    set.finish();
  }

  /// Removes one stored value equal to `value` -- the same stored key and, where T has an
  /// operator==, an equal value -- found through its key; returns whether there was one.
  /// Thread-safe under concurrent (beside inserts, queries and other erases) and locked. Once it
  /// has returned true, no query returns the removed value and size() counts it out. Its slot is
  /// reclaimed when its leaf is compacted (once a quarter of the leaf is dead, which also
  /// tightens the leaf's region) or its subtree rebuilt (every size() / 4 erases one erase
  /// surveys the tree and rebuilds what erases left less than half full or too deep), so memory,
  /// depth and query time stay those of a tree of the live values.
  /// Expected cost: one descent by the splits, one leaf scan and one leaf lock; amortised, at most
  /// four values copied by compactions and a survey and rebuild share of O(log n).
  /// Throws: std::invalid_argument for an invalid key (the tree is unchanged).
  bool erase(const T& value) {
    detail::scratch<scalar> q(core_.layout.dim), rp(core_.layout.rp());
    encode(value, q.data(), rp.data());
    return detail::kd::erase_value(core_, q.data(), rp.data(), value);
  }

  /// Removes, for each value of `items` (a sized range of T), one stored value equal to it, as
  /// erase(value) does, and returns how many it removed (a value stored twice and listed twice
  /// goes twice; one listed but absent counts nothing). Thread-safe as erase(value). Each value is
  /// removed at its own [erase.mark] (the call is not one atomic step): queries that overlap it
  /// may see some of the values removed and others not yet; once it returns, every removed value
  /// is gone. It descends for up to 16 values at once, a level of each in turn, so that the cache
  /// misses of their descents overlap.
  /// Throws: std::invalid_argument if any key is invalid (checked before any change: the tree is
  /// unchanged); std::bad_alloc before any change.
  template <std::ranges::input_range R>
  requires std::ranges::sized_range<R> && std::convertible_to < std::ranges::range_reference_t<R>,
  const T& > &&(!std::convertible_to<R, const T&>)std::size_t erase(R&& items) {
    const std::size_t n = static_cast<std::size_t>(std::ranges::size(items));
    if (n == 0) return 0;
    using reference = std::ranges::range_reference_t<R>;
    if constexpr (!std::is_lvalue_reference_v<reference> ||
                  !std::is_same_v<std::remove_cvref_t<reference>, T>) {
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
      const std::size_t dim = core_.layout.dim, rpn = core_.layout.rp();
      const auto flat = std::make_unique_for_overwrite<scalar[]>(n * dim);
      const auto rps = std::make_unique_for_overwrite<scalar[]>(n * rpn);
      for (std::size_t i = 0; i < n; ++i) encode(*v[i], flat.get() + i * dim, rps.get() + i * rpn);
      return detail::kd::erase_values(core_, v, flat.get(), rps.get());
    }
  }

  /// Removes every value v for which pred(v) holds, and returns how many it removed. Thread-safe
  /// under concurrent (beside inserts, erases and queries) and locked. It visits the leaves one at
  /// a time, each under its lock, and removes each value at its own [erase.mark] (not one atomic
  /// step): every value inserted before the call began and matching pred is removed; a value
  /// inserted concurrently escapes it if its insert reaches a leaf after erase_if has left that
  /// leaf, or is removed otherwise; values inserted after it returns are kept. Queries that
  /// overlap it may see some matching values removed and others not yet. pred is called under a
  /// leaf lock, at most once per stored value, and must not call into this tree. A rebuild does
  /// not run meanwhile: erase_if waits for a running one.
  /// Cost: O(n) calls of pred, plus the survey and rebuild of what it left sparse.
  /// Throws: whatever pred throws; the values removed before it threw stay removed.
  template <class Pred>
  std::size_t erase_if(Pred pred) {
    return detail::kd::erase_all_matching(core_, pred);
  }

  /// Calls f(const T&) once for every value in the tree. Safe beside concurrent inserts: every
  /// value inserted before the call is visited once, a concurrent one at most once.
  template <class F>
  void for_each(F&& f) const {
    std::shared_lock guard(core_.structure_lock);
    const read_guard reading(core_.reclaimer);
    detail::kd::walk(core_, core_.root->child.load(std::memory_order_acquire), f);  // [child.read]
  }

  /// Removes every value. Never thread-safe. Throws: std::bad_alloc (the tree is then unchanged).
  void clear() {
    auto* fresh = detail::kd::make_root_link(core_);
    free_all();
    core_.root = fresh;
    core_.size.store(0, std::memory_order_relaxed);  // [size.count]; clear is never concurrent
  }

 private:
  friend struct detail::kd::access;
  using core_type = detail::kd::core<T, Space, Policy, LeafSize>;
  using scalar = typename core_type::scalar;
  using read_guard = typename core_type::read_guard;

  /// The stored form and region point of value's key. Throws: std::invalid_argument for an
  /// invalid key, before anything is written to the tree.
  void encode(const T& value, scalar* flat, scalar* rp) const {
    core_.space.encode(std::invoke(key_of_, value), flat);
    core_.space.to_region_point(flat, rp);
  }
  /// Frees every node; the root link is then dangling. Not shared: no order needed.
  void free_all() noexcept {
    core_.reclaimer.drain();
    detail::kd::free_subtree(core_.layout, core_.root->child.load(std::memory_order_relaxed));
    detail::kd::free_root_link(core_, core_.root);
  }
  /// Exchanges everything two quiescent trees hold (their reclaimers drained).
  void swap_contents(kd_tree& o) {
    core_.swap_contents(o.core_);
    using std::swap;
    swap(key_of_, o.key_of_);
  }

  core_type core_;
  [[no_unique_address]] KeyOf key_of_;
};

}  // namespace cknn
