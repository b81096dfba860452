#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/adapters.hpp -- every structure behind one small interface, on key ids of a workload.
//
// An adapter stores ids (cknn_bench::id_t) of a workload's keys and answers queries by id:
//   insert(id); nearest(q, out); nearest_k(q, k, out); within(q, r, out)  -- out: std::vector<hit>
//   static constexpr bool inserts      (false: a static index, built once by build(n))
//   static constexpr bool thread_safe  (false: only one thread at a time, see rw_locked)
//   lock_wait_ns()                     (time spent waiting for the bench's lock; 0 if none)
//   shape()                            (depth, leaf fill, structure bytes where the structure says)
// A static index (inserts == false) has build(n, threads) instead of insert. The concept
// `adapter` checks that much; the optional capabilities, each a named concept that the runs test
// with `if constexpr`, are:
//   erases:          erase(id); erase_each(ids)  -- ids: a std::vector<id_t>, erased in one call
//   answers_batches: batch_k(first, count, k, threads); batch_r(first, count, r, threads)  --
//                    query keys [first, first + count) on `threads` threads, answers kept;
//                    batch_hits(i, out) (query first + i's answer in the last batch);
//                    static constexpr bool batch_parallel (false: one thread whatever asked)
//   approximates:    nearest_k_approx(q, k, eps, out)  -- the rows of approximate k-nearest
//   counts_visits:   a type `counted`, the same structure on a counting_space, constructible
//                    like A  -- the rows' key distances and region bounds per query
// A hit carries the distance the structure reported, or NaN where it reports none (OMPL); the
// checker recomputes every distance from the id anyway. rw_locked<A> puts any adapter behind a
// std::shared_mutex (insert and erase exclusive, queries shared unless A says otherwise) and
// accounts for the time spent waiting for it: the paper's shaded regions.
// Thread contract: as each structure's; rw_locked adapters are safe from any threads.
#include <atomic>
#include <cmath>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <limits>
#include <mutex>
#include <numeric>
#include <shared_mutex>
#include <span>
#include <vector>

#include <cknn/cknn.hpp>

#include "lockfree_kd_tree.hpp"
#include "timing.hpp"
#include "workloads.hpp"

namespace cknn_bench {

struct hit {
  id_t id;
  double distance;  // as reported by the structure; NaN if it reports none
};

/// What a structure can tell about its own shape; NaN where it cannot.
struct shape_info {
  double depth = std::numeric_limits<double>::quiet_NaN();
  double mean_leaf_fill = std::numeric_limits<double>::quiet_NaN();
  double bytes = std::numeric_limits<double>::quiet_NaN();
};

inline constexpr double no_distance = std::numeric_limits<double>::quiet_NaN();

/// The protocol every structure in the bench follows (see the top of this file).
template <class A>
concept adapter = requires(const A& a, id_t q, std::size_t k, double r, std::vector<hit>& out) {
  requires std::same_as<decltype(A::inserts), const bool>;
  requires std::same_as<decltype(A::thread_safe), const bool>;
  a.nearest(q, out);
  a.nearest_k(q, k, out);
  a.within(q, r, out);
  { a.lock_wait_ns() } -> std::convertible_to<std::uint64_t>;
  { a.shape() } -> std::same_as<shape_info>;
};

/// Erases single values and lists of them (the churn workload).
template <class A>
concept erases = adapter<A> && requires(A& a, id_t i, const std::vector<id_t>& ids) {
  a.erase(i);
  a.erase_each(ids);
};

/// Answers a range of query keys in one call (a static index's batch rows).
template <class A>
concept answers_batches = adapter<A> &&
    requires(A& a, id_t first, std::size_t n, std::vector<hit>& out) {
  requires std::same_as<decltype(A::batch_parallel), const bool>;
  a.batch_k(first, n, n, n);
  a.batch_r(first, n, 0.0, n);
  a.batch_hits(n, out);
};

/// Answers approximate k-nearest queries (the approximate rows).
template <class A>
concept approximates = adapter<A> &&
    requires(const A& a, id_t q, std::size_t k, std::vector<hit>& out) {
  a.nearest_k_approx(q, k, 0.0, out);
};

/// Names the same structure on a counting_space (the rows' visits per query).
template <class A>
concept counts_visits = adapter<A> && requires {
  typename A::counted;
};

/// Looks a key up by id: the KeyOf of cknn structures that store ids.
template <class W>
struct key_of_id {
  const W* w;
  const typename W::key_type& operator()(id_t i) const noexcept { return w->keys[i]; }
};

template <class N>
void copy_hits(const std::vector<N>& in, std::vector<hit>& out) {
  out.clear();
  for (const auto& n : in) out.push_back(hit{n.value, n.distance});
}

// ---- cknn ------------------------------------------------------------------------------------

/// A structure with cknn's interface (Structure: cknn::kd_tree, cknn::linear or the lock-free
/// baseline) over ids. shape() reports what Structure's stats() says: depth and bytes, and the
/// mean leaf fill where it has leaves.
template <class W, class Structure, bool ThreadSafe>
class cknn_adapter {
 public:
  static constexpr bool inserts = true;
  static constexpr bool thread_safe = ThreadSafe;
  static constexpr bool shared_queries = true;
  cknn_adapter(const W& w, std::size_t) : s_(w.space, key_of_id<W>{&w}), w_(w) {}
  void insert(id_t i) { s_.insert(i); }
  void erase(id_t i) requires requires(Structure& s) { s.erase(i); }
  { s_.erase(i); }
  /// One range erase of every id in `ids`.
  void erase_each(const std::vector<id_t>& ids) requires requires(Structure& s) { s.erase(ids); }
  { s_.erase(ids); }
  void nearest(id_t q, std::vector<hit>& out) const {
    out.clear();
    if (const auto n = s_.nearest(w_.key(q))) out.push_back(hit{n->value, n->distance});
  }
  void nearest_k(id_t q, std::size_t k, std::vector<hit>& out) const {
    thread_local std::vector<typename Structure::neighbor_type> buf;
    s_.nearest(w_.key(q), k, buf);
    copy_hits(buf, out);
  }
  void within(id_t q, double r, std::vector<hit>& out) const {
    thread_local std::vector<typename Structure::neighbor_type> buf;
    s_.within(w_.key(q), r, buf);
    copy_hits(buf, out);
  }
  std::uint64_t lock_wait_ns() const { return 0; }
  shape_info shape() const {
    shape_info s;
    auto fill = [&](const auto& t) {
      s.depth = double(t.depth), s.bytes = double(t.bytes);
      if constexpr (requires { t.mean_leaf_fill; }) s.mean_leaf_fill = t.mean_leaf_fill;
    };
    if constexpr (requires { cknn::stats(s_); })
      fill(cknn::stats(s_));  // kd_tree
    else if constexpr (requires {
                         s_.stats().depth;
                         s_.stats().bytes;
                       })
      fill(s_.stats());
    return s;
  }

 protected:
  Structure s_;
  const W& w_;
};

/// Space with the protocol of Space that counts, per thread, the key distances and region
/// bounds a tree evaluates: the machine-independent cost of a query.
template <class Space>
struct counting_space : Space {
  using scalar = typename Space::scalar;
  struct counts {
    std::size_t keys = 0, bounds = 0;
  };
  static counts& tally() {
    thread_local counts c;
    return c;
  }
  counting_space(const Space& s)
      : Space(s) {}  // NOLINT: implicit, as the adapters construct trees from W::space
  scalar rdistance(const scalar* a, const scalar* b) const noexcept {
    ++tally().keys;
    return Space::rdistance(a, b);
  }
  scalar rdistance_capped(const scalar* a, const scalar* b, scalar cap) const noexcept
      requires(cknn::declares<Space>(cknn::feature::capped_distance)) {
    ++tally().keys;
    return Space::rdistance_capped(a, b, cap);
  }
  template <cknn::region_view<scalar> Region>
  scalar region_rbound(Region r, const scalar* q) const noexcept {
    ++tally().bounds;
    return Space::region_rbound(r, q);
  }
  template <cknn::region_view<scalar> Region>
  scalar region_rbound_capped(Region r, const scalar* q, scalar cap) const noexcept
      requires(cknn::declares<Space>(cknn::feature::capped_bound)) {
    ++tally().bounds;
    return Space::region_rbound_capped(r, q, cap);
  }
};

template <class W, class Policy, std::size_t LeafSize = cknn::default_leaf_size>
using cknn_tree =
    cknn_adapter<W, cknn::kd_tree<id_t, typename W::space_type, key_of_id<W>, Policy, LeafSize>,
                 !std::is_same_v<Policy, cknn::single_thread>>;
/// cknn's concurrent tree as a static index: build(n, threads) is one insert(range, threads) of
/// the first n ids into the empty tree (the balanced bulk build); batches go through
/// cknn::batch_nearest and cknn::batch_within.
template <class W>
class cknn_bulk : public cknn_tree<W, cknn::concurrent> {
  using base = cknn_tree<W, cknn::concurrent>;
  using tree_type = cknn::kd_tree<id_t, typename W::space_type, key_of_id<W>>;
  using neighbor_type = typename tree_type::neighbor_type;

 public:
  static constexpr bool inserts = false;
  static constexpr bool batch_parallel = true;
  using base::base;
  void build(std::size_t n, std::size_t threads) {
    std::vector<id_t> ids(n);
    std::iota(ids.begin(), ids.end(), id_t{0});
    this->s_.insert(ids, threads);
  }
  void batch_k(id_t first, std::size_t count, std::size_t k, std::size_t threads) {
    knn_.resize(count * k);
    k_ = k, radius_batch_ = false;
    cknn::batch_nearest(this->s_, queries(first, count), k, std::span(knn_), missing,
                        {.threads = threads});
  }
  void batch_r(id_t first, std::size_t count, double r, std::size_t threads) {
    radius_batch_ = true;
    cknn::batch_within(this->s_, queries(first, count), r, offsets_, values_, threads);
  }
  void batch_hits(std::size_t i, std::vector<hit>& out) const {
    out.clear();
    if (radius_batch_) {
      for (std::size_t j = offsets_[i]; j < offsets_[i + 1]; ++j)
        out.push_back(hit{values_[j].value, values_[j].distance});
      return;
    }
    for (std::size_t j = i * k_; j < (i + 1) * k_ && knn_[j].value != missing.value; ++j)
      out.push_back(hit{knn_[j].value, knn_[j].distance});
  }

 private:
  static constexpr neighbor_type missing{std::numeric_limits<id_t>::max(),
                                         std::numeric_limits<double>::infinity()};
  std::span<const typename W::key_type> queries(id_t first, std::size_t count) const {
    return {this->w_.keys.data() + first, count};
  }
  std::vector<neighbor_type> knn_, values_;
  std::vector<std::size_t> offsets_;
  std::size_t k_ = 0;
  bool radius_batch_ = false;
};

/// cknn-concurrent (leaves of LeafSize) on the counting space: run only to count what queries
/// visit.
template <class W, std::size_t LeafSize = cknn::default_leaf_size>
using cknn_counted = cknn_adapter<W,
                                  cknn::kd_tree<id_t, counting_space<typename W::space_type>,
                                                key_of_id<W>, cknn::concurrent, LeafSize>,
                                  true>;
/// cknn-concurrent (leaves of LeafSize), the structure the other rows are compared with: besides
/// the protocol it counts what its queries visit (counted) and, at the default leaf size, answers
/// approximate k-nearest queries.
template <class W, std::size_t LeafSize = cknn::default_leaf_size>
class cknn_reference : public cknn_tree<W, cknn::concurrent, LeafSize> {
  using base = cknn_tree<W, cknn::concurrent, LeafSize>;

 public:
  using counted = cknn_counted<W, LeafSize>;
  using base::base;
  /// The approximate k nearest (eps > 0: the i-th within (1 + eps) of the true i-th distance).
  void nearest_k_approx(id_t q, std::size_t k, double eps, std::vector<hit>& out) const
      requires(LeafSize == cknn::default_leaf_size) {
    thread_local std::vector<cknn::neighbor<id_t, double>> buf;
    this->s_.nearest(this->w_.key(q), k, buf, eps);
    copy_hits(buf, out);
  }
};

template <class W, class Policy>
using cknn_linear =
    cknn_adapter<W, cknn::linear<id_t, typename W::space_type, key_of_id<W>, Policy>,
                 !std::is_same_v<Policy, cknn::single_thread>>;

// ---- the paper's prior work ------------------------------------------------------------------

/// The paper's point-per-node lock-free kd-tree (baselines/), with cknn's interface.
template <class W>
using lockfree_adapter =
    cknn_adapter<W, cknn_baselines::lockfree_kd_tree<id_t, typename W::space_type, key_of_id<W>>,
                 true>;

// ---- a reader/writer lock around a structure that is not thread-safe ------------------------

/// std::shared_mutex that adds up the time callers spend blocked. An uncontended acquisition
/// costs one try_lock and no clock reads.
class timed_rwlock {
 public:
  void lock() {
    if (m_.try_lock()) return;
    const auto t0 = clock_type::now();
    m_.lock();
    account(t0);
  }
  void unlock() { m_.unlock(); }
  void lock_shared() {
    if (m_.try_lock_shared()) return;
    const auto t0 = clock_type::now();
    m_.lock_shared();
    account(t0);
  }
  void unlock_shared() { m_.unlock_shared(); }
  std::uint64_t wait_ns() const { return wait_ns_.load(std::memory_order_relaxed); }

 private:
  void account(clock_type::time_point t0) {
    // relaxed: a statistic summed by every waiter and read after the threads are joined.
    wait_ns_.fetch_add(static_cast<std::uint64_t>(ns_since(t0)), std::memory_order_relaxed);
  }
  std::shared_mutex m_;
  std::atomic<std::uint64_t> wait_ns_{0};
};

/// Inner behind a timed_rwlock: insert (and erase, where Inner erases) exclusive; queries shared if
/// Inner::shared_queries, else exclusive (a structure whose const queries write to itself).
template <class Inner>
class rw_locked {
 public:
  static constexpr bool inserts = Inner::inserts;
  static constexpr bool thread_safe = true;
  static constexpr bool shared_queries = Inner::shared_queries;
  template <class W>
  rw_locked(const W& w, std::size_t capacity) : inner_(w, capacity) {}
  void insert(id_t i) {
    std::lock_guard g(lock_);
    inner_.insert(i);
  }
  void erase(id_t i) requires erases<Inner> {
    std::lock_guard g(lock_);
    inner_.erase(i);
  }
  /// Erases every id in `ids` under one acquisition of the lock.
  void erase_each(const std::vector<id_t>& ids) requires erases<Inner> {
    std::lock_guard g(lock_);
    inner_.erase_each(ids);
  }
  void build(std::size_t n, std::size_t threads) { inner_.build(n, threads); }
  void nearest(id_t q, std::vector<hit>& out) const {
    query([&] { inner_.nearest(q, out); });
  }
  void nearest_k(id_t q, std::size_t k, std::vector<hit>& out) const {
    query([&] { inner_.nearest_k(q, k, out); });
  }
  void within(id_t q, double r, std::vector<hit>& out) const {
    query([&] { inner_.within(q, r, out); });
  }
  std::uint64_t lock_wait_ns() const { return lock_.wait_ns(); }
  shape_info shape() const { return inner_.shape(); }

 private:
  template <class F>
  void query(F&& f) const {
    if constexpr (shared_queries) {
      std::shared_lock g(lock_);
      f();
    } else {
      std::lock_guard g(lock_);
      f();
    }
  }
  Inner inner_;
  mutable timed_rwlock lock_;
};

}  // namespace cknn_bench
