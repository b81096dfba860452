#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/flann_peer.hpp -- FLANN's exact single kd-tree (KDTreeSingleIndex), built once from all n
// keys: queries only, like nanoflann-static; R^3 only. Same interface as adapters.hpp.
//
// FLANN's KDTreeSingleIndex::addPoints rebuilds the whole tree on every call, so FLANN has no
// dynamic exact structure worth timing per insert; only the static one runs. FLANN takes the
// squared radius as a float: the adapter rounds it up and drops what lies beyond the true radius,
// so that rounding never loses or adds a result. Distances come back squared; hits carry roots.
// Batches go through FLANN's own batch knnSearch / radiusSearch with SearchParams::cores set to
// the thread count; FLANN parallelises them with OpenMP, so they run on several threads only where
// the bench is compiled with OpenMP (batch_parallel). Its build runs on one thread.
// Thread contract: read-only after build(); concurrent queries are safe.
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <vector>

#include <flann/flann.hpp>

#include "adapters.hpp"

namespace cknn_bench {

template <class W>
class flann_static {
  using index = flann::Index<flann::L2<double>>;
  static constexpr std::size_t dim = W::keys_type::dimension;

 public:
  static constexpr bool inserts = false;
  static constexpr bool thread_safe = true;
  static constexpr bool shared_queries = true;
#ifdef _OPENMP
  static constexpr bool batch_parallel = true;
#else
  static constexpr bool batch_parallel = false;
#endif
  flann_static(const W& w, std::size_t) : w_(w) {}
  void build(std::size_t n, std::size_t) {
    // The workload's keys are contiguous Eigen::Vector3d: a row-major n x 3 matrix of doubles.
    const flann::Matrix<double> data(const_cast<double*>(w_.keys[0].data()), n, dim);
    index_ = std::make_unique<index>(data, flann::KDTreeSingleIndexParams(10));
    index_->buildIndex();
  }
  void nearest(id_t q, std::vector<hit>& out) const { nearest_k(q, 1, out); }
  void nearest_k(id_t q, std::size_t k, std::vector<hit>& out) const {
    thread_local std::vector<std::size_t> rows;
    thread_local std::vector<double> d2;
    rows.resize(k), d2.resize(k);
    flann::Matrix<std::size_t> mi(rows.data(), 1, k);
    flann::Matrix<double> md(d2.data(), 1, k);
    const std::size_t found =
        static_cast<std::size_t>(index_->knnSearch(query(q), mi, md, k, params()));
    out.clear();
    for (std::size_t i = 0; i < std::min(found, k); ++i)
      out.push_back(hit{static_cast<id_t>(rows[i]), std::sqrt(d2[i])});
  }
  void within(id_t q, double r, std::vector<hit>& out) const {
    thread_local std::vector<std::vector<std::size_t>> rows;
    thread_local std::vector<std::vector<double>> d2;
    const double r2 = r * r;
    const float wide =
        std::nextafter(static_cast<float>(r2), std::numeric_limits<float>::infinity());
    index_->radiusSearch(query(q), rows, d2, wide, params());
    out.clear();
    for (std::size_t i = 0; i < rows[0].size(); ++i)
      if (d2[0][i] <= r2) out.push_back(hit{static_cast<id_t>(rows[0][i]), std::sqrt(d2[0][i])});
  }
  void batch_k(id_t first, std::size_t count, std::size_t k, std::size_t threads) {
    rows_.resize(count * k),
        d2_.assign(count * k, std::numeric_limits<double>::infinity());  // inf: not found
    k_ = k, radius_batch_ = false;
    flann::Matrix<std::size_t> mi(rows_.data(), count, k);
    flann::Matrix<double> md(d2_.data(), count, k);
    index_->knnSearch(query(first, count), mi, md, k, params(threads));
  }
  void batch_r(id_t first, std::size_t count, double r, std::size_t threads) {
    r2_ = r * r, radius_batch_ = true;
    const float wide =
        std::nextafter(static_cast<float>(r2_), std::numeric_limits<float>::infinity());
    index_->radiusSearch(query(first, count), radius_rows_, radius_d2_, wide, params(threads));
  }
  void batch_hits(std::size_t i, std::vector<hit>& out) const {
    out.clear();
    if (radius_batch_) {
      for (std::size_t j = 0; j < radius_rows_[i].size(); ++j)
        if (radius_d2_[i][j] <= r2_)
          out.push_back(hit{static_cast<id_t>(radius_rows_[i][j]), std::sqrt(radius_d2_[i][j])});
      return;
    }
    for (std::size_t j = i * k_; j < (i + 1) * k_ && std::isfinite(d2_[j]); ++j)
      out.push_back(hit{static_cast<id_t>(rows_[j]), std::sqrt(d2_[j])});
  }
  std::uint64_t lock_wait_ns() const { return 0; }
  shape_info shape() const { return {}; }

 private:
  flann::Matrix<double> query(id_t q, std::size_t count = 1) const {
    return flann::Matrix<double>(const_cast<double*>(w_.keys[q].data()), count, dim);
  }
  static flann::SearchParams params(std::size_t cores = 1) {
    flann::SearchParams p(flann::FLANN_CHECKS_UNLIMITED, 0, true);
    p.cores = static_cast<int>(cores);
    return p;
  }
  const W& w_;
  std::unique_ptr<index> index_;
  // the last batch's answers: k-nearest rows of k (inf: none), or radius lists (squared distances)
  std::vector<std::size_t> rows_;
  std::vector<double> d2_;
  std::vector<std::vector<std::size_t>> radius_rows_;
  std::vector<std::vector<double>> radius_d2_;
  std::size_t k_ = 0;
  double r2_ = 0;
  bool radius_batch_ = false;
};

}  // namespace cknn_bench
