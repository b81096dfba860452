// SPDX-License-Identifier: BSD-3-Clause
// cknn._cknn._PointTree: n fixed points of R^m in a cknn::kd_tree under one L^p metric (any
// p >= 1, or inf), each axis open or periodic, answering whole batches of k-nearest and radius
// queries on several threads with the GIL released. cknn.cKDTree (python/cknn/_ckdtree.py)
// validates the arguments and shapes the answers as scipy's cKDTree does; this class checks what
// keeps it memory-safe and what the C++ spaces check themselves.
//
// Index i is row i of the data. A missing neighbour has index n and distance inf.
// Thread contract: after construction every method is const and may run beside every other.
#include "point_tree.hpp"

#include <pybind11/numpy.h>
#include <pybind11/stl.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>
#include <memory>
#include <mutex>
#include <numeric>
#include <optional>
#include <ranges>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

#include <cknn/cknn.hpp>
#include <cknn/detail/exponent.hpp>
#include <cknn/detail/parallel.hpp>

namespace py = pybind11;

namespace {

using index_t = std::int64_t;

/// R^m modulo per-axis periods L_i, where L_i = 0 leaves axis i open, with the L^p metric (any
/// p >= 1, or inf). cknn::torus needs every period positive; scipy's boxsize allows zeros. Per
/// axis the gap is |a_i - b_i| on an open axis and min(|a_i - b_i|, L_i - |a_i - b_i|) of the
/// wrapped coordinates on a periodic one; the region bound takes, per axis, the gap to the
/// nearer end of the region's interval (the shorter way round where periodic).
class partly_periodic {
 public:
  using scalar = double;
  using distance_type = double;
  using key_type = Eigen::VectorXd;

  /// Throws: std::invalid_argument for a negative or non-finite period, or unless p >= 1.
  partly_periodic(Eigen::VectorXd periods, double p) : periods_(std::move(periods)), exponent_(p) {
    for (Eigen::Index i = 0; i < periods_.size(); ++i)
      if (!(std::isfinite(periods_[i]) && periods_[i] >= 0))
        throw std::invalid_argument("period " + std::to_string(i) + " is " +
                                    std::to_string(periods_[i]) + " (must be >= 0 and finite)");
  }

  double distance(const key_type& a, const key_type& b) const {
    key_type x(a.size()), y(b.size());
    encode(a, x.data());
    encode(b, y.data());
    return unreduce(rdistance(x.data(), y.data()));
  }
  std::size_t dimension() const noexcept { return static_cast<std::size_t>(periods_.size()); }
  std::size_t region_point_size() const noexcept { return dimension(); }
  /// Stores the key, wrapped into [0, L_i) on periodic axes. Throws: std::invalid_argument for
  /// a key of the wrong size or with a NaN or infinite entry.
  void encode(const key_type& k, double* out) const {
    if (k.size() != periods_.size())
      throw std::invalid_argument("key has " + std::to_string(k.size()) + " coordinates, the box " +
                                  std::to_string(periods_.size()));
    for (Eigen::Index i = 0; i < k.size(); ++i) {
      if (!std::isfinite(k[i]))
        throw std::invalid_argument("key coordinate " + std::to_string(i) + " is " +
                                    std::to_string(k[i]) + " (not finite)");
      out[i] = wrap(k[i], periods_[i]);
    }
  }
  void to_region_point(const double* stored, double* out) const noexcept {
    std::copy(stored, stored + dimension(), out);
  }
  double rdistance(const double* a, const double* b) const noexcept {
    double acc = 0;
    for (std::size_t i = 0; i < dimension(); ++i) {
      const double d = std::abs(a[i] - b[i]), l = periods_[static_cast<Eigen::Index>(i)];
      acc = exponent_.accumulate(acc, l > 0 ? std::min(d, l - d) : d);
    }
    return acc;
  }
  double reduce(double d) const noexcept { return exponent_.reduce(d); }
  double unreduce(double r) const noexcept { return exponent_.unreduce(r); }
  /// Reduced lower bound from stored key q to the box of a region; +inf for the empty box. The
  /// end gaps are rounded as rdistance rounds a key's gap, so no key inside has a smaller one.
  template <cknn::region_view<double> Region>
  double region_rbound(Region r, const double* q) const noexcept {
    double acc = 0;
    for (std::size_t i = 0; i < dimension(); ++i) {
      const double lo = r.lo(i), hi = r.hi(i), x = q[i], l = periods_[static_cast<Eigen::Index>(i)];
      if (lo > hi) return std::numeric_limits<double>::infinity();  // no key yet
      double gap = 0;
      if (x > hi)
        gap = l > 0 ? std::min(x - hi, l - (x - lo)) : x - hi;
      else if (x < lo)
        gap = l > 0 ? std::min(lo - x, l - (hi - x)) : lo - x;
      acc = exponent_.accumulate(acc, std::max(gap, 0.0));
    }
    return acc;
  }
  /// The coordinate whose interval is widest.
  template <cknn::region_view<double> Region>
  cknn::split_candidate<double> best_split(Region r) const noexcept {
    cknn::split_candidate<double> best{0, -std::numeric_limits<double>::infinity()};
    for (std::size_t i = 0; i < dimension(); ++i)
      if (r.hi(i) - r.lo(i) > best.extent) best = {i, r.hi(i) - r.lo(i)};
    return best;
  }

 private:
  /// x on an open axis (l = 0); else x wrapped into [0, l), clamped below l against rounding.
  static double wrap(double x, double l) noexcept {
    if (l == 0) return x;
    double w = x - l * std::floor(x / l);
    if (!(w < l)) w = 0;
    return std::max(w, 0.0);
  }

  Eigen::VectorXd periods_;
  cknn::detail::exponent<double> exponent_;
};
static_assert(cknn::space<partly_periodic>);

/// Every query's neighbours within its radius: query i's are [offsets[i], offsets[i + 1]) of
/// ids and distances, by ascending index.
struct ball_answers {
  std::vector<std::size_t> offsets;
  std::vector<index_t> ids;
  std::vector<double> distances;
};

/// What _PointTree needs from a tree, whatever its space. Query rows are `width` doubles each.
class any_point_tree {
 public:
  virtual ~any_point_tree() = default;
  /// The k nearest of each of q rows within options.radius (inclusive), into dist and idx
  /// (q * k each, row-major); `missing` and inf where fewer are found.
  virtual void nearest(const double* x, std::size_t q, std::size_t k,
                       const cknn::batch_options& options, index_t missing, double* dist,
                       index_t* idx) const = 0;
  /// Every point within radii[i] (inclusive) of row i, for q rows, on `threads` threads.
  virtual ball_answers within(const double* x, std::size_t q, const double* radii,
                              std::size_t threads) const = 0;
  /// Leaves and branches of the tree.
  virtual std::size_t nodes() const = 0;
};

template <class Space>
class point_tree_of final : public any_point_tree {
  using key_type = typename Space::key_type;
  static key_type key_at(const double* row, std::size_t width) {
    return Eigen::Map<const key_type>(row, static_cast<Eigen::Index>(width));
  }
  struct key_of_index {
    const double* rows;
    std::size_t width;
    key_type operator()(index_t i) const {
      return key_at(rows + static_cast<std::size_t>(i) * width, width);
    }
  };
  using tree_t = cknn::kd_tree<index_t, Space, key_of_index>;
  using neighbor_t = typename tree_t::neighbor_type;

 public:
  /// Builds the tree over rows (n * width doubles) on every core. Throws: std::invalid_argument
  /// for a row the space refuses.
  point_tree_of(Space space, std::shared_ptr<const std::vector<double>> rows, std::size_t width)
      : rows_(std::move(rows)),
        width_(width),
        tree_(std::move(space), key_of_index{rows_->data(), width}) {
    std::vector<index_t> ids(rows_->size() / width_);
    std::iota(ids.begin(), ids.end(), index_t{0});
    tree_.insert(ids, 0);
  }

  void nearest(const double* x, std::size_t q, std::size_t k, const cknn::batch_options& options,
               index_t missing, double* dist, index_t* idx) const override {
    const auto keys =
        std::views::iota(std::size_t{0}, q) |
        std::views::transform([x, w = width_](std::size_t i) { return key_at(x + i * w, w); });
    cknn::batch_nearest(
        tree_, keys, k,
        [&](std::size_t i, std::span<const neighbor_t> row) {
          double* d = dist + i * k;
          index_t* v = idx + i * k;
          for (std::size_t j = 0; j < row.size(); ++j) d[j] = row[j].distance, v[j] = row[j].value;
          std::fill(d + row.size(), d + k, std::numeric_limits<double>::infinity());
          std::fill(v + row.size(), v + k, missing);
        },
        options);
  }

  ball_answers within(const double* x, std::size_t q, const double* radii,
                      std::size_t threads) const override {
    struct block {
      std::size_t first;
      std::vector<index_t> ids;
      std::vector<double> distances;
    };
    std::vector<std::size_t> counts(q);
    std::vector<block> blocks;
    std::mutex blocks_lock;
    cknn::detail::parallel_chunks(threads, q, 64, [&](std::size_t b, std::size_t e) {
      block mine{b, {}, {}};
      std::vector<neighbor_t> row;
      for (std::size_t i = b; i < e; ++i) {
        tree_.within(key_at(x + i * width_, width_), radii[i], row);
        std::sort(row.begin(), row.end(),
                  [](const neighbor_t& a, const neighbor_t& c) { return a.value < c.value; });
        counts[i] = row.size();
        for (const auto& n : row) mine.ids.push_back(n.value), mine.distances.push_back(n.distance);
      }
      const std::lock_guard guard(blocks_lock);
      blocks.push_back(std::move(mine));
    });
    std::sort(blocks.begin(), blocks.end(),
              [](const block& a, const block& c) { return a.first < c.first; });
    ball_answers out;
    out.offsets.resize(q + 1);
    for (std::size_t i = 0; i < q; ++i) out.offsets[i + 1] = out.offsets[i] + counts[i];
    out.ids.reserve(out.offsets[q]);
    out.distances.reserve(out.offsets[q]);
    for (const auto& b : blocks) {
      out.ids.insert(out.ids.end(), b.ids.begin(), b.ids.end());
      out.distances.insert(out.distances.end(), b.distances.begin(), b.distances.end());
    }
    return out;
  }

  std::size_t nodes() const override {
    const auto s = cknn::stats(tree_);
    return s.leaves + s.branches;
  }

 private:
  std::shared_ptr<const std::vector<double>> rows_;  // before tree_: the tree's KeyOf reads it
  std::size_t width_;
  tree_t tree_;
};

using rows_array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// Rows of width `width` in a (q, width) array. Throws: std::invalid_argument for another shape.
std::size_t rows_of(const rows_array& a, std::size_t width, const char* what) {
  if (a.ndim() != 2 || static_cast<std::size_t>(a.shape(1)) != width)
    throw std::invalid_argument(std::string(what) + " must have shape (q, " +
                                std::to_string(width) + ")");
  return static_cast<std::size_t>(a.shape(0));
}

template <class T>
py::array_t<T> to_numpy(const std::vector<T>& v) {
  py::array_t<T> a(static_cast<py::ssize_t>(v.size()));
  if (!v.empty()) std::memcpy(a.mutable_data(), v.data(), v.size() * sizeof(T));
  return a;
}

class point_tree_py {
 public:
  point_tree_py(const rows_array& data, double p, const std::optional<rows_array>& boxsize) {
    if (data.ndim() != 2 || data.shape(1) < 1)
      throw std::invalid_argument("data must have shape (n, m) with m >= 1");
    n_ = static_cast<std::size_t>(data.shape(0));
    width_ = static_cast<std::size_t>(data.shape(1));
    periods_ = Eigen::VectorXd::Zero(static_cast<Eigen::Index>(width_));
    if (boxsize) {
      if (boxsize->ndim() != 1 || static_cast<std::size_t>(boxsize->size()) != width_)
        throw std::invalid_argument("boxsize must have shape (" + std::to_string(width_) + ",)");
      std::copy(boxsize->data(), boxsize->data() + width_, periods_.data());
    }
    rows_ = std::make_shared<const std::vector<double>>(data.data(), data.data() + n_ * width_);
    build(p);
  }
  /// A tree over the same points and box under exponent p; the points are shared, not copied.
  point_tree_py with_exponent(double p) const {
    point_tree_py other(*this);
    other.build(p);
    return other;
  }

  py::tuple nearest(const rows_array& x, std::size_t k, double eps, double distance_upper_bound,
                    std::size_t threads) const {
    const std::size_t q = rows_of(x, width_, "x");
    if (k < 1) throw std::invalid_argument("k must be >= 1");
    if (threads < 1) throw std::invalid_argument("threads must be >= 1");
    if (!(distance_upper_bound >= 0))
      throw std::invalid_argument("distance_upper_bound must be >= 0");
    const std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(q), static_cast<py::ssize_t>(k)};
    py::array_t<double> dist(shape);
    py::array_t<index_t> idx(shape);
    double* d = dist.mutable_data();
    index_t* i = idx.mutable_data();
    const auto missing = static_cast<index_t>(n_);
    {
      py::gil_scoped_release free;
      if (distance_upper_bound == 0) {  // strictly closer than 0: nothing
        std::fill(d, d + q * k, std::numeric_limits<double>::infinity());
        std::fill(i, i + q * k, missing);
      } else {
        // Neighbours strictly closer than the bound; cknn's radius is inclusive.
        const double radius = std::isinf(distance_upper_bound)
                                  ? distance_upper_bound
                                  : std::nextafter(distance_upper_bound, 0.0);
        tree_->nearest(x.data(), q, k, {.threads = threads, .radius = radius, .eps = eps}, missing,
                       d, i);
      }
    }
    return py::make_tuple(dist, idx);
  }

  py::tuple within(const rows_array& x, const rows_array& radii, std::size_t threads) const {
    const std::size_t q = rows_of(x, width_, "x");
    if (radii.ndim() != 1 || static_cast<std::size_t>(radii.size()) != q)
      throw std::invalid_argument("r must have one radius per query row");
    if (threads < 1) throw std::invalid_argument("threads must be >= 1");
    ball_answers a;
    {
      py::gil_scoped_release free;
      a = tree_->within(x.data(), q, radii.data(), threads);
    }
    std::vector<index_t> offsets(a.offsets.begin(), a.offsets.end());
    return py::make_tuple(to_numpy(offsets), to_numpy(a.ids), to_numpy(a.distances));
  }

  std::size_t nodes() const { return tree_->nodes(); }

 private:
  /// Replaces tree_ by a tree over rows_ under exponent p and periods_. Throws:
  /// std::invalid_argument for p < 1 or a row the space refuses.
  void build(double p) {
    const bool any_periodic = (periods_.array() != 0).any();
    const bool all_periodic = (periods_.array() > 0).all();
    py::gil_scoped_release free;
    if (!any_periodic && p == 2 && width_ == 3)
      tree_ = std::make_shared<point_tree_of<cknn::l2<3>>>(cknn::l2<3>{}, rows_, width_);
    else if (!any_periodic)
      tree_ = std::make_shared<point_tree_of<cknn::lp_norm<Eigen::Dynamic>>>(
          cknn::lp_norm<Eigen::Dynamic>{width_, p}, rows_, width_);
    else if (all_periodic)
      tree_ = std::make_shared<point_tree_of<cknn::torus<Eigen::Dynamic>>>(
          cknn::torus<Eigen::Dynamic>{periods_, p}, rows_, width_);
    else
      tree_ = std::make_shared<point_tree_of<partly_periodic>>(partly_periodic{periods_, p}, rows_,
                                                               width_);
  }

  std::size_t n_ = 0, width_ = 0;
  Eigen::VectorXd periods_;  // 0: an open axis
  std::shared_ptr<const std::vector<double>> rows_;
  std::shared_ptr<const any_point_tree> tree_;
};

constexpr const char* point_tree_doc = R"doc(The C++ tree behind cknn.cKDTree; use cKDTree instead.

Parameters
----------
data : ndarray of float64, shape (n, m)
    The points, finite; row i is index i.
p : float
    The Minkowski exponent, >= 1 or inf.
boxsize : ndarray of float64, shape (m,), optional
    Per-axis periods; 0 leaves an axis open. Periodic coordinates are wrapped into [0, L).

Raises
------
ValueError
    For a wrong shape, a non-finite point, p < 1 or a negative or non-finite period.
)doc";

constexpr const char* point_with_exponent_doc =
    R"doc(This tree's points and box under another exponent.

Parameters
----------
p : float
    The Minkowski exponent, >= 1 or inf.

Returns
-------
tree : _PointTree
    A new tree sharing this one's points.
)doc";

constexpr const char* point_nearest_doc = R"doc(The k nearest points of each query row.

Parameters
----------
x : ndarray of float64, shape (q, m)
    Finite query rows.
k : int
    Neighbours per row, >= 1.
eps : float
    Approximation, >= 0 (see cKDTree.query).
distance_upper_bound : float
    Only points strictly closer than this, >= 0.
threads : int
    Threads to use, >= 1.

Returns
-------
distances : ndarray of float64, shape (q, k)
    Ascending; inf past the last neighbour found.
indices : ndarray of int64, shape (q, k)
    The neighbours' rows; n past the last neighbour found.
)doc";

constexpr const char* point_within_doc =
    R"doc(Every point within radii[i] (inclusive) of query row i.

Parameters
----------
x : ndarray of float64, shape (q, m)
    Finite query rows.
radii : ndarray of float64, shape (q,)
    One radius per row, >= 0.
threads : int
    Threads to use, >= 1.

Returns
-------
offsets : ndarray of int64, shape (q + 1,)
    Row i's neighbours are [offsets[i], offsets[i + 1]) of the two arrays below.
indices : ndarray of int64
    Ascending within each row.
distances : ndarray of float64
    The distance of each index to its query row.
)doc";

}  // namespace

void bind_point_tree(py::module_& m) {
  py::class_<point_tree_py>(m, "_PointTree", point_tree_doc)
      .def(py::init<const rows_array&, double, const std::optional<rows_array>&>(), py::arg("data"),
           py::arg("p"), py::arg("boxsize") = py::none())
      .def("with_exponent", &point_tree_py::with_exponent, py::arg("p"), point_with_exponent_doc)
      .def("nearest", &point_tree_py::nearest, py::arg("x"), py::arg("k"), py::arg("eps"),
           py::arg("distance_upper_bound"), py::arg("threads"), point_nearest_doc)
      .def("within", &point_tree_py::within, py::arg("x"), py::arg("radii"), py::arg("threads"),
           point_within_doc)
      .def_property_readonly("nodes", &point_tree_py::nodes,
                             "int: leaves and branches of the tree.");
}
