#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/linear.hpp -- brute-force search with kd_tree's interface: the reference the tests trust.
//
// Values live in an append-only sequence of chunks that never move (chunk c holds 64 * 2^c
// entries), so that queries scan without a lock while inserts append. Every query computes the
// distance to every stored key; use it as an oracle, for tiny sets, or as a benchmark baseline.
// It uses the same space protocol and result sets as kd_tree, so equal inputs give bit-equal
// distances. erase marks a slot dead (queries skip it); the slot and its value stay allocated
// until clear() or destruction, because concurrent queries may still be reading them.
//
// Thread contract: under `concurrent`, inserts and erases are serialised by a spin lock (an erase
// holds it only to mark the slot it found) and queries are wait-free (a value becomes visible
// with a release store of the count); under `locked`, a std::shared_mutex (exclusive for insert
// and erase, shared for queries); under `single_thread`, nothing. clear(), move construction,
// move assignment and destruction are never thread-safe.
//
//   cknn::linear<Eigen::Vector3d, cknn::l2<3>> oracle;
//   oracle.insert(p);
//   auto n = oracle.nearest(q);
#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <shared_mutex>
#include <type_traits>
#include <utility>
#include <vector>

#include "detail/chunks.hpp"
#include "detail/results.hpp"
#include "detail/same_value.hpp"
#include "detail/sync.hpp"
#include "neighbor.hpp"
#include "policy.hpp"
#include "space.hpp"

namespace cknn {

template <class T, class Space, class KeyOf = std::identity, class Policy = concurrent>
class linear {
  static_assert(metric_space<Space>,
                "cknn: Space does not satisfy cknn::metric_space (see cknn/space.hpp)");
  static_assert(detail::checked_features<Space>::ok);
  using traits = detail::policy_traits<Policy>;
  using scalar = typename Space::scalar;
  template <class X>
  using cell = typename traits::template cell_type<X>;

 public:
  using value_type = T;
  using space_type = Space;
  using key_type = typename Space::key_type;
  using distance_type = typename Space::distance_type;
  using neighbor_type = neighbor<T, distance_type>;

  explicit linear(Space space = {}, KeyOf key_of = {})
      : space_(std::move(space)), key_of_(std::move(key_of)), dim_(space_.dimension()) {}
  linear(const linear&) = delete;
  linear& operator=(const linear&) = delete;
  /// Takes other's values; other is left empty (with its space and key function moved from).
  /// Never thread-safe: no operation may run on either structure.
  linear(linear&& other) noexcept(
      std::is_nothrow_move_constructible_v<Space>&& std::is_nothrow_move_constructible_v<KeyOf>)
      : space_(std::move(other.space_)), key_of_(std::move(other.key_of_)), dim_(other.dim_) {
    take(other);
  }
  /// Destroys this structure's values and takes other's; other is left empty. Never thread-safe.
  linear& operator=(linear&& other) noexcept(
      std::is_nothrow_move_assignable_v<Space>&& std::is_nothrow_move_assignable_v<KeyOf>) {
    if (this == &other) return *this;
    space_ = std::move(other.space_);
    key_of_ = std::move(other.key_of_);
    release();
    dim_ = other.dim_;
    take(other);
    return *this;
  }
  ~linear() { release(); }

  /// Throws: std::invalid_argument for an invalid key (nothing changes); std::bad_alloc.
  void insert(const T& value) {
    detail::scratch<scalar> flat(dim_);
    space_.encode(std::invoke(key_of_, value), flat.data());
    std::lock_guard structure(structure_lock_);
    std::lock_guard appender(insert_lock_);
    const std::size_t n = count_.load(std::memory_order_relaxed);  // guarded by insert_lock_
    const auto [c, i] = chunks::locate(n);
    chunk* ch = chunks_[c].load(std::memory_order_relaxed);  // guarded by insert_lock_
    if (!ch) {
      ch = new chunk(chunks::capacity(c), dim_);
      // relaxed: readers only touch chunk c after acquiring a count that covers it, and that
      // count is released below, after this store ([count.publish]).
      chunks_[c].store(ch, std::memory_order_relaxed);
    }
    ::new (ch->values() + i) T(value);
    std::copy(flat.data(), flat.data() + dim_, ch->keys.get() + i * dim_);
    // [count.publish] release: entry n is complete; pairs with [count.read].
    count_.store(n + 1, std::memory_order_release);  // LINEARIZES insert
    live_.store(live_.load(std::memory_order_relaxed) + 1,
                std::memory_order_relaxed);  // [live.count]
  }

  /// Removes one stored value equal to `value` -- the same stored key and, where T has an
  /// operator==, an equal value; returns whether there was one. Thread-safe under concurrent
  /// (beside inserts, queries and other erases) and locked. Once it has returned true, no query
  /// returns the removed value and size() counts it out. Cost: one scan, plus the insert lock.
  /// Throws: std::invalid_argument for an invalid key (nothing changes).
  bool erase(const T& value) {
    detail::scratch<scalar> q(dim_);
    space_.encode(std::invoke(key_of_, value), q.data());
    std::lock_guard structure(structure_lock_);
    // Find a live match without the lock, then mark it under the lock if it is still live: slots
    // never change once published and marks are only set under the lock, so a slot found dead
    // stays dead and the search resumes after it.
    for (std::size_t from = 0;;) {
      const std::size_t i = find_live(q.data(), value, from);
      if (i == npos) return false;
      std::lock_guard writer(insert_lock_);
      cell<bool>& mark = erased_slot(i);
      if (!mark.load(std::memory_order_relaxed)) {  // guarded by insert_lock_
        // [erase.mark] relaxed: queries that happen after this erase returns see it by coherence;
        // the next erase sees it through the insert lock.
        mark.store(true, std::memory_order_relaxed);  // LINEARIZES erase
        live_.store(live_.load(std::memory_order_relaxed) - 1,
                    std::memory_order_relaxed);  // [live.count]
        return true;
      }
      from = i + 1;  // another erase took it
    }
  }

  /// Number of values whose insert has completed, minus those whose erase has.
  std::size_t size() const noexcept {
    return live_.load(std::memory_order_relaxed);
  }  // [live.count]
  bool empty() const noexcept { return size() == 0; }
  const Space& space() const noexcept { return space_; }

  std::optional<neighbor_type> nearest(const key_type& key) const {
    detail::scratch<scalar> q(dim_);
    space_.encode(key, q.data());
    std::shared_lock guard(structure_lock_);
    detail::nearest_one<Space, T> set;
    scan(q.data(), set);
    return set.finish(space_);
  }
  void nearest(const key_type& key, std::size_t k, std::vector<neighbor_type>& out) const {
    nearest(key, k, std::numeric_limits<distance_type>::infinity(), out);
  }
  void nearest(const key_type& key, std::size_t k, distance_type radius,
               std::vector<neighbor_type>& out) const {
    detail::check_radius(radius);
    detail::scratch<scalar> q(dim_);
    space_.encode(key, q.data());
    out.clear();
    if (k == 0) return;
    std::shared_lock guard(structure_lock_);
    detail::k_nearest<Space, T> set{space_, k, radius, out};
    scan(q.data(), set);
    set.finish();
  }
  void within(const key_type& key, distance_type radius, std::vector<neighbor_type>& out) const {
    detail::check_radius(radius);
    detail::scratch<scalar> q(dim_);
    space_.encode(key, q.data());
    std::shared_lock guard(structure_lock_);
    detail::within_radius<Space, T> set{space_, radius, out};
    scan(q.data(), set);
    set.finish();
  }
  /// Calls f(const T&) once for every value. Safe beside concurrent inserts and erases: every
  /// value inserted before the call and not erased is visited once, a concurrent one at most once.
  template <class F>
  void for_each(F&& f) const {
    std::shared_lock guard(structure_lock_);
    each([&](const scalar*, const T& v) { f(v); });
  }
  /// Never thread-safe.
  void clear() { release(); }

 private:
  static constexpr std::size_t first_chunk = 64;
  static constexpr std::size_t max_chunks = 48;
  static constexpr std::size_t npos = std::numeric_limits<std::size_t>::max();
  using chunks = detail::chunk_index<first_chunk>;

  struct chunk {
    chunk(std::size_t cap, std::size_t dim)
        : keys(std::make_unique<scalar[]>(cap * dim)),
          erased(std::make_unique<cell<bool>[]>(cap)),
          storage(static_cast<std::byte*>(
              ::operator new (cap * sizeof(T), std::align_val_t{alignof(T)}))) {}
    ~chunk() { ::operator delete (storage, std::align_val_t{alignof(T)}); }
    T* values() noexcept { return std::launder(reinterpret_cast<T*>(storage)); }
    std::unique_ptr<scalar[]> keys;
    // [erase.mark]/[erase.read]: erased[i] turns true once, under insert_lock_, and never back.
    std::unique_ptr<cell<bool>[]> erased;
    std::byte* storage;
  };

  /// The erase mark of published entry n.
  cell<bool>& erased_slot(std::size_t n) const noexcept {
    const auto [c, i] = chunks::locate(n);
    return chunks_[c].load(std::memory_order_relaxed)->erased[i];  // covered by [count.read]
  }
  /// Index of the first live entry at or after `from` with stored key q and a value the same as
  /// `value`, or npos.
  std::size_t find_live(const scalar* q, const T& value, std::size_t from) const {
    const std::size_t n = count_.load(std::memory_order_acquire);  // [count.read]
    for (std::size_t e = from; e < n; ++e) {
      const auto [c, i] = chunks::locate(e);
      chunk* ch = chunks_[c].load(std::memory_order_relaxed);  // covered by [count.read]
      // [erase.read] relaxed, as in each.
      if (!ch->erased[i].load(std::memory_order_relaxed) &&
          std::equal(q, q + dim_, ch->keys.get() + i * dim_) &&
          detail::same_value(ch->values()[i], value))
        return e;
    }
    return npos;
  }

  /// Calls f(key, value) for every live published entry, in insertion order.
  template <class F>
  void each(F&& f) const {
    const std::size_t n = count_.load(std::memory_order_acquire);  // [count.read]
    for (std::size_t c = 0, done = 0; done < n; ++c) {
      chunk* ch = chunks_[c].load(std::memory_order_relaxed);  // covered by [count.read]
      const std::size_t m = std::min(chunks::capacity(c), n - done);
      const scalar* k = ch->keys.get();
      const T* v = ch->values();
      for (std::size_t i = 0; i < m; ++i, k += dim_) {
        // [erase.read] relaxed: an erase that happened before this call set the mark before that,
        // so coherence makes this load see it; a concurrent erase may or may not be seen.
        if (!ch->erased[i].load(std::memory_order_relaxed)) f(k, v[i]);
      }
      done += m;
    }
  }
  template <class Set>
  void scan(const scalar* q, Set& set) const {
    each([&](const scalar* k, const T& v) {
      set.offer(detail::reduced_distance(space_, q, k, set.cap()), v);
    });
  }
  void release() noexcept {
    const std::size_t n =
        count_.load(std::memory_order_relaxed);  // teardown or clear: not concurrent
    for (std::size_t c = 0, done = 0; c < max_chunks; ++c) {
      chunk* ch = chunks_[c].load(std::memory_order_relaxed);  // teardown or clear: not concurrent
      if (!ch) continue;
      const std::size_t m = std::min(chunks::capacity(c), n - std::min(n, done));
      for (std::size_t i = 0; i < m; ++i) ch->values()[i].~T();
      done += chunks::capacity(c);
      delete ch;
      chunks_[c].store(nullptr, std::memory_order_relaxed);  // teardown or clear: not concurrent
    }
    count_.store(0, std::memory_order_relaxed);  // teardown or clear: not concurrent
    live_.store(0, std::memory_order_relaxed);
  }
  /// Moves other's chunks here (this holds none); other is left empty. Not concurrent.
  void take(linear& other) noexcept {
    for (std::size_t c = 0; c < max_chunks; ++c) {  // relaxed: moves are never concurrent
      chunks_[c].store(other.chunks_[c].load(std::memory_order_relaxed), std::memory_order_relaxed);
      other.chunks_[c].store(nullptr, std::memory_order_relaxed);
    }
    count_.store(other.count_.load(std::memory_order_relaxed), std::memory_order_relaxed);
    live_.store(other.live_.load(std::memory_order_relaxed), std::memory_order_relaxed);
    other.count_.store(0, std::memory_order_relaxed);
    other.live_.store(0, std::memory_order_relaxed);
  }

  Space space_;
  [[no_unique_address]] KeyOf key_of_;
  std::size_t dim_;
  std::array<cell<chunk*>, max_chunks> chunks_{};  // written under insert_lock_, see insert
  cell<std::size_t> count_{0};  // [count.publish]/[count.read]: published entries
  // [live.count] relaxed: entries minus erased ones, a statistic; written under insert_lock_, so
  // it never wraps below zero, and nothing is published through it.
  cell<std::size_t> live_{0};
  typename traits::leaf_lock insert_lock_;  // serialises concurrent inserts
  mutable typename traits::structure_lock structure_lock_;
};

}  // namespace cknn
