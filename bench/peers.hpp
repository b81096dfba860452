#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/peers.hpp -- adapters for the structures users would pick instead: OMPL's GNAT and linear
// search, nanoflann's dynamic and static kd-trees (R^n only). Same interface as adapters.hpp.
//
// None of them is thread-safe for inserts, so the bench puts each behind rw_locked. OMPL's GNAT
// writes a member (offset_) inside its const queries, so its queries take the lock exclusively;
// sharing a reader lock there would be a data race. OMPL's distance function is the workload's
// cknn space distance, the same metric every other structure uses. nanoflann reports squared L2
// distances; the adapter takes the square root so that hits carry true distances. The static
// nanoflann index answers batches as a user would: a plain loop of its queries, split across
// threads in contiguous blocks by cknn::detail::parallel_chunks (nanoflann has no batch call).
// Thread contract: not thread-safe (wrap in rw_locked); the static nanoflann index is read-only
// after build() and safe for concurrent queries.
#include <cmath>
#include <cstddef>
#include <memory>
#include <utility>
#include <vector>

// nanoflann 1.4 leaves a bounding box uninitialised on a path GCC 12 cannot rule out after
// inlining; the warning is about nanoflann's code, not ours.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <nanoflann.hpp>
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif
#include <ompl/datastructures/NearestNeighborsGNAT.h>
#include <ompl/datastructures/NearestNeighborsLinear.h>

#include <cknn/detail/parallel.hpp>

#include "adapters.hpp"

namespace cknn_bench {

// ---- OMPL ------------------------------------------------------------------------------------

template <class W, class NN, bool SharedQueries>
class ompl_adapter {
 public:
  static constexpr bool inserts = true;
  static constexpr bool thread_safe = false;
  static constexpr bool shared_queries = SharedQueries;
  ompl_adapter(const W& w, std::size_t) {
    const W* wp = &w;
    nn_.setDistanceFunction([wp](const id_t& a, const id_t& b) { return wp->distance(a, b); });
  }
  void insert(id_t i) { nn_.add(i); }
  void erase(id_t i) { nn_.remove(i); }
  void erase_each(const std::vector<id_t>& ids) {
    for (id_t i : ids) nn_.remove(i);
  }
  void nearest(id_t q, std::vector<hit>& out) const {
    out.clear();
    if (nn_.size()) out.push_back(hit{nn_.nearest(q), no_distance});
  }
  void nearest_k(id_t q, std::size_t k, std::vector<hit>& out) const {
    thread_local std::vector<id_t> buf;
    nn_.nearestK(q, k, buf);
    to_hits(buf, out);
  }
  void within(id_t q, double r, std::vector<hit>& out) const {
    thread_local std::vector<id_t> buf;
    nn_.nearestR(q, r, buf);
    to_hits(buf, out);
  }
  std::uint64_t lock_wait_ns() const { return 0; }
  shape_info shape() const { return {}; }

 private:
  static void to_hits(const std::vector<id_t>& ids, std::vector<hit>& out) {
    out.clear();
    for (id_t i : ids) out.push_back(hit{i, no_distance});
  }
  mutable NN nn_;  // mutable: OMPL's query functions are const, but GNAT's write offset_
};

template <class W>
using ompl_gnat = ompl_adapter<W, ompl::NearestNeighborsGNAT<id_t>, false>;
template <class W>
using ompl_linear = ompl_adapter<W, ompl::NearestNeighborsLinear<id_t>, true>;

// ---- nanoflann (R^n workloads) ----------------------------------------------------------------

/// nanoflann's dataset interface over the ids an index holds: index slot i is workload key ids[i].
template <class W>
struct nanoflann_cloud {
  const W* w;
  std::vector<id_t> ids;
  std::size_t kdtree_get_point_count() const { return ids.size(); }
  double kdtree_get_pt(id_t slot, std::size_t d) const {
    return w->keys[ids[slot]][static_cast<Eigen::Index>(d)];
  }
  template <class Box>
  bool kdtree_get_bbox(Box&) const {
    return false;
  }
};

/// Queries shared by the dynamic and the static index (Index::findNeighbors).
template <class W, class Index>
struct nanoflann_queries {
  static void nearest(const W& w, const Index& idx, const nanoflann_cloud<W>& c, id_t q,
                      std::vector<hit>& out) {
    nearest_k(w, idx, c, q, 1, out);
  }
  static void nearest_k(const W& w, const Index& idx, const nanoflann_cloud<W>& c, id_t q,
                        std::size_t k, std::vector<hit>& out) {
    thread_local std::vector<id_t> slots;
    thread_local std::vector<double> d2;
    slots.resize(k), d2.resize(k);
    nanoflann::KNNResultSet<double, id_t> set(k);
    set.init(slots.data(), d2.data());
    idx.findNeighbors(set, w.key(q).data(), nanoflann::SearchParams());
    out.clear();
    for (std::size_t i = 0; i < set.size(); ++i)
      out.push_back(hit{c.ids[slots[i]], std::sqrt(d2[i])});
  }
  static void within(const W& w, const Index& idx, const nanoflann_cloud<W>& c, id_t q, double r,
                     std::vector<hit>& out) {
    thread_local std::vector<std::pair<id_t, double>> found;
    found.clear();
    nanoflann::RadiusResultSet<double, id_t> set(r * r, found);  // squared radius: L2_Simple
    idx.findNeighbors(set, w.key(q).data(), nanoflann::SearchParams());
    std::sort(found.begin(), found.end(),
              [](const auto& a, const auto& b) { return a.second < b.second; });
    out.clear();
    for (const auto& [slot, d2] : found) out.push_back(hit{c.ids[slot], std::sqrt(d2)});
  }
};

template <class W>
using nanoflann_metric = nanoflann::L2_Simple_Adaptor<double, nanoflann_cloud<W>, double, id_t>;
inline constexpr std::size_t nanoflann_leaf = 10;  // nanoflann's default leaf_max_size

/// KDTreeSingleIndexDynamicAdaptor: a forest of static trees rebuilt in powers of two. Erasable:
/// also erase (nanoflann's removePoint, a lazy deletion: the point stays in its tree, marked),
/// which keeps a slot for every id below the capacity.
template <class W, bool Erasable = false>
class nanoflann_dynamic {
  static constexpr int dim = W::keys_type::dimension;
  using index = nanoflann::KDTreeSingleIndexDynamicAdaptor<nanoflann_metric<W>, nanoflann_cloud<W>,
                                                           dim, id_t>;
  using queries = nanoflann_queries<W, index>;

 public:
  static constexpr bool inserts = true;
  static constexpr bool thread_safe = false;
  static constexpr bool shared_queries = true;
  nanoflann_dynamic(const W& w, std::size_t capacity)
      : w_(w),
        cloud_{&w, {}},
        index_(dim, cloud_, nanoflann::KDTreeSingleIndexAdaptorParams(nanoflann_leaf),
               std::max<std::size_t>(capacity, 2)) {
    cloud_.ids.reserve(capacity);
    if constexpr (Erasable) slot_of_.resize(capacity, 0);
  }
  void insert(id_t i) {
    const auto slot = static_cast<id_t>(cloud_.ids.size());
    cloud_.ids.push_back(i);
    if constexpr (Erasable) slot_of_[i] = slot;
    index_.addPoints(slot, slot);
  }
  void erase(id_t i) requires Erasable { index_.removePoint(slot_of_[i]); }
  void erase_each(const std::vector<id_t>& ids) requires Erasable {
    for (id_t i : ids) index_.removePoint(slot_of_[i]);
  }
  void nearest(id_t q, std::vector<hit>& out) const {
    queries::nearest(w_, index_, cloud_, q, out);
  }
  void nearest_k(id_t q, std::size_t k, std::vector<hit>& out) const {
    queries::nearest_k(w_, index_, cloud_, q, k, out);
  }
  void within(id_t q, double r, std::vector<hit>& out) const {
    queries::within(w_, index_, cloud_, q, r, out);
  }
  std::uint64_t lock_wait_ns() const { return 0; }
  shape_info shape() const { return {}; }

 private:
  const W& w_;
  nanoflann_cloud<W> cloud_;
  // Erasable: the slot of every inserted id (ids below the capacity); otherwise empty.
  std::vector<id_t> slot_of_;
  index index_;
};

/// KDTreeSingleIndexAdaptor built once from all n keys: queries only, the best a static tree can
/// do. Read-only after build(), so queries from many threads need no lock. nanoflann 1.4 builds
/// on one thread whatever `threads` asks.
template <class W>
class nanoflann_static {
  static constexpr int dim = W::keys_type::dimension;
  using index =
      nanoflann::KDTreeSingleIndexAdaptor<nanoflann_metric<W>, nanoflann_cloud<W>, dim, id_t>;
  using queries = nanoflann_queries<W, index>;

 public:
  static constexpr bool inserts = false;
  static constexpr bool thread_safe = true;
  static constexpr bool shared_queries = true;
  static constexpr bool batch_parallel = true;
  nanoflann_static(const W& w, std::size_t) : w_(w), cloud_{&w, {}} {}
  void build(std::size_t n, std::size_t) {
    cloud_.ids.resize(n);
    for (std::size_t i = 0; i < n; ++i) cloud_.ids[i] = static_cast<id_t>(i);
    index_ = std::make_unique<index>(dim, cloud_,
                                     nanoflann::KDTreeSingleIndexAdaptorParams(nanoflann_leaf));
    index_->buildIndex();
  }
  void nearest(id_t q, std::vector<hit>& out) const {
    queries::nearest(w_, *index_, cloud_, q, out);
  }
  void nearest_k(id_t q, std::size_t k, std::vector<hit>& out) const {
    queries::nearest_k(w_, *index_, cloud_, q, k, out);
  }
  void within(id_t q, double r, std::vector<hit>& out) const {
    queries::within(w_, *index_, cloud_, q, r, out);
  }
  void batch_k(id_t first, std::size_t count, std::size_t k, std::size_t threads) {
    slots_.resize(count * k), d2_.resize(count * k), found_.resize(count);
    k_ = k, radius_batch_ = false;
    in_blocks(threads, count, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i) {
        nanoflann::KNNResultSet<double, id_t> set(k);
        set.init(slots_.data() + i * k, d2_.data() + i * k);
        index_->findNeighbors(set, w_.key(static_cast<id_t>(first + i)).data(),
                              nanoflann::SearchParams());
        found_[i] = set.size();
      }
    });
  }
  void batch_r(id_t first, std::size_t count, double r, std::size_t threads) {
    matches_.resize(count);
    radius_batch_ = true;
    in_blocks(threads, count, [&](std::size_t b, std::size_t e) {
      for (std::size_t i = b; i < e; ++i)  // sorted by distance (SearchParams' default)
        index_->radiusSearch(w_.key(static_cast<id_t>(first + i)).data(), r * r, matches_[i],
                             nanoflann::SearchParams());
    });
  }
  void batch_hits(std::size_t i, std::vector<hit>& out) const {
    out.clear();
    if (radius_batch_) {
      for (const auto& [slot, d2] : matches_[i])
        out.push_back(hit{cloud_.ids[slot], std::sqrt(d2)});
      return;
    }
    for (std::size_t j = i * k_; j < i * k_ + found_[i]; ++j)
      out.push_back(hit{cloud_.ids[slots_[j]], std::sqrt(d2_[j])});
  }
  std::uint64_t lock_wait_ns() const { return 0; }
  shape_info shape() const { return {}; }

 private:
  /// Calls f(b, e) on contiguous blocks covering [0, count) from `threads` threads (the caller
  /// among them), blocks of ceil(count / threads) queries handed out by cknn's own fork-join.
  template <class F>
  static void in_blocks(std::size_t threads, std::size_t count, F&& f) {
    const std::size_t per = (count + threads - 1) / std::max<std::size_t>(threads, 1);
    cknn::detail::parallel_chunks(threads, count, per, std::forward<F>(f));
  }
  const W& w_;
  nanoflann_cloud<W> cloud_;
  std::unique_ptr<index> index_;
  // the last batch's answers: k-nearest rows of k slots (found_[i] of them valid), or radius lists
  std::vector<id_t> slots_;
  std::vector<double> d2_;
  std::vector<std::size_t> found_;
  std::vector<std::vector<std::pair<id_t, double>>> matches_;
  std::size_t k_ = 0;
  bool radius_batch_ = false;
};

}  // namespace cknn_bench
