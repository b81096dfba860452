#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/flann_peer.hpp -- FLANN's exact single kd-tree (KDTreeSingleIndex), built once from all n
// keys: queries only, like nanoflann-static; R^3 only. Same interface as adapters.hpp.
//
// FLANN's KDTreeSingleIndex::addPoints rebuilds the whole tree on every call, so FLANN has no
// dynamic exact structure worth timing per insert; only the static one runs. FLANN takes the
// squared radius as a float: the adapter rounds it up and drops what lies beyond the true radius,
// so that rounding never loses or adds a result. Distances come back squared; hits carry roots.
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
  flann_static(const W& w, std::size_t) : w_(w) {}
  void build(std::size_t n) {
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
    const std::size_t found = static_cast<std::size_t>(index_->knnSearch(query(q), mi, md, k, params()));
    out.clear();
    for (std::size_t i = 0; i < std::min(found, k); ++i)
      out.push_back(hit{static_cast<id_t>(rows[i]), std::sqrt(d2[i])});
  }
  void within(id_t q, double r, std::vector<hit>& out) const {
    thread_local std::vector<std::vector<std::size_t>> rows;
    thread_local std::vector<std::vector<double>> d2;
    const double r2 = r * r;
    const float wide = std::nextafter(static_cast<float>(r2), std::numeric_limits<float>::infinity());
    index_->radiusSearch(query(q), rows, d2, wide, params());
    out.clear();
    for (std::size_t i = 0; i < rows[0].size(); ++i)
      if (d2[0][i] <= r2) out.push_back(hit{static_cast<id_t>(rows[0][i]), std::sqrt(d2[0][i])});
  }
  std::uint64_t lock_wait_ns() const { return 0; }
  shape_info shape() const { return {}; }

 private:
  flann::Matrix<double> query(id_t q) const {
    return flann::Matrix<double>(const_cast<double*>(w_.keys[q].data()), 1, dim);
  }
  static flann::SearchParams params() { return flann::SearchParams(flann::FLANN_CHECKS_UNLIMITED, 0, true); }
  const W& w_;
  std::unique_ptr<index> index_;
};

}  // namespace cknn_bench
