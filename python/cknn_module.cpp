// SPDX-License-Identifier: BSD-3-Clause
// The extension `cknn._cknn` behind the Python package `cknn` (python/cknn/): a KDTree over R^n
// (L1, L2, Linf), SO(2), SO(3), SE(2) and SE(3) that takes and returns numpy arrays, stores int64
// ids, and releases the GIL while it works. CKNN_VERSION (the CMake project version) is its
// `__version__`; python/cknn/_cknn.pyi mirrors every name and signature defined here and in
// python/point_tree.cpp, which adds `_PointTree`, the static tree behind cknn.cKDTree.
//
// Each tree is a cknn::kd_tree whose values are ids; the key of id i is row i of an append-only
// store of rows (the Python layout: so3 (qx, qy, qz, qw), se3 (x, y, z, qx, qy, qz, qw)), which
// the tree reads through its KeyOf when it inserts or erases. The store's rows never move (chunk c
// holds 1024 * 2^c rows), so a thread that reads a row while another appends needs no lock.
// Thread contract: every method may run beside every other from any Python thread (the tree is
// cknn::concurrent; appends to the store are serialised by a mutex).
//
//   t = cknn.KDTree("se3", weights=(1.0, 100.0)); ids = t.insert(poses); d, i = t.query(q, k=4)
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cknn/cknn.hpp>
#include <cknn/detail/chunks.hpp>

#include "point_tree.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <optional>
#include <ranges>
#include <span>
#include <stdexcept>
#include <string>
#include <vector>

namespace py = pybind11;

namespace {

using id_t = std::int64_t;

/// Append-only rows of `width` doubles; row i is id i's key.
class row_store {
 public:
  explicit row_store(std::size_t width) : width_(width) {}
  row_store(const row_store&) = delete;
  row_store& operator=(const row_store&) = delete;
  ~row_store() {
    for (auto& c : chunks_) delete[] c.load(std::memory_order_relaxed);  // teardown: not shared
  }
  /// Appends n rows; returns the id of the first.
  id_t append(const double* rows, std::size_t n) {
    const std::lock_guard guard(append_lock_);
    const std::size_t first = count_.load(std::memory_order_relaxed);  // guarded by append_lock_
    for (std::size_t i = 0; i < n; ++i) {
      const auto [c, j] = chunks::locate(first + i);
      double* chunk = chunks_[c].load(std::memory_order_relaxed);  // guarded by append_lock_
      if (!chunk) {
        chunk = new double[chunks::capacity(c) * width_];
        // [store.chunk] release: pairs with the acquire in row(); the chunk is allocated.
        chunks_[c].store(chunk, std::memory_order_release);
      }
      std::copy(rows + i * width_, rows + (i + 1) * width_, chunk + j * width_);
    }
    // [store.count] release: rows below the count are written; pairs with size().
    count_.store(first + n, std::memory_order_release);
    return static_cast<id_t>(first);
  }
  std::size_t size() const noexcept {
    return count_.load(std::memory_order_acquire);  // [store.count]
  }
  /// Row i; i < a size() this thread has read, or an id the tree holds (inserted after append).
  const double* row(std::size_t i) const noexcept {
    const auto [c, j] = chunks::locate(i);
    return chunks_[c].load(std::memory_order_acquire) + j * width_;  // [store.chunk]
  }

 private:
  using chunks = cknn::detail::chunk_index<1024>;  // rows never move as the store grows
  std::size_t width_;
  std::array<std::atomic<double*>, 44> chunks_{};
  std::atomic<std::size_t> count_{0};
  std::mutex append_lock_;
};

// ---- keys from rows, per space ---------------------------------------------------------------
template <class Space>
struct rows;
template <int N, class Base>
struct vector_rows {
  static std::size_t width(const Base& s) { return s.dimension(); }
  static typename Base::key_type key(const double* r, const Base& s) {
    typename Base::key_type k(static_cast<Eigen::Index>(s.dimension()));
    for (std::size_t i = 0; i < s.dimension(); ++i) k[static_cast<Eigen::Index>(i)] = r[i];
    return k;
  }
};
template <int N>
struct rows<cknn::l1<N>> : vector_rows<N, cknn::l1<N>> {};
template <int N>
struct rows<cknn::l2<N>> : vector_rows<N, cknn::l2<N>> {};
template <int N>
struct rows<cknn::linf<N>> : vector_rows<N, cknn::linf<N>> {};
template <>
struct rows<cknn::so2<>> {
  static std::size_t width(const cknn::so2<>&) { return 1; }
  static double key(const double* r, const cknn::so2<>&) { return r[0]; }
};
inline Eigen::Quaterniond quaternion(const double* r) {
  return {r[3], r[0], r[1], r[2]};  // Eigen's order: (w, x, y, z)
}
template <>
struct rows<cknn::so3<>> {
  static std::size_t width(const cknn::so3<>&) { return 4; }
  static Eigen::Quaterniond key(const double* r, const cknn::so3<>&) { return quaternion(r); }
};
template <>
struct rows<cknn::se2<>> {
  static std::size_t width(const cknn::se2<>&) { return 3; }
  static cknn::se2<>::key_type key(const double* r, const cknn::se2<>&) {
    return {Eigen::Vector2d(r[0], r[1]), r[2]};
  }
};
template <>
struct rows<cknn::se3<>> {
  static std::size_t width(const cknn::se3<>&) { return 7; }
  static cknn::se3<>::key_type key(const double* r, const cknn::se3<>&) {
    return {Eigen::Vector3d(r[0], r[1], r[2]), quaternion(r + 3)};
  }
};

/// What KDTree needs from a tree, whatever its space.
class any_tree {
 public:
  virtual ~any_tree() = default;
  virtual std::size_t width() const = 0;
  virtual std::size_t size() const = 0;
  /// Validates every row, then stores and inserts them; returns the first id.
  virtual id_t insert(const double* r, std::size_t n, std::size_t threads) = 0;
  virtual void query(const double* x, std::size_t m, std::size_t k, double eps, double radius,
                     std::size_t threads, double* dist, id_t* idx) const = 0;
  virtual void ball(const double* x, std::size_t m, double r, std::size_t threads,
                    std::vector<std::size_t>& offsets, std::vector<id_t>& ids) const = 0;
  /// Ids must be valid (checked by the caller against size of the store).
  virtual std::size_t erase(const id_t* ids, std::size_t n) = 0;
  virtual std::size_t stored() const = 0;  // ids handed out
  /// Copies the stored rows of ids[0, n) to out (n * width()); ids valid as for erase.
  virtual void copy_rows(const id_t* ids, std::size_t n, double* out) const = 0;
  /// The ids in the tree (inserted, not erased), ascending. Not beside writers.
  virtual std::vector<id_t> live_ids() const = 0;
  /// Into an empty tree: stores rows r[0, n) as ids 0..n-1 and inserts the ids live[0, m), which
  /// must ascend strictly below n. Throws: std::invalid_argument for a bad id or row.
  virtual void restore(const double* r, std::size_t n, const id_t* live, std::size_t m) = 0;
};

template <class Space>
class tree_of final : public any_tree {
  struct key_of_id {
    const row_store* store;
    const Space* space;
    typename Space::key_type operator()(id_t id) const {
      return rows<Space>::key(store->row(static_cast<std::size_t>(id)), *space);
    }
  };
  using tree_t = cknn::kd_tree<id_t, Space, key_of_id>;

 public:
  explicit tree_of(Space s)
      : space_(std::move(s)),
        store_(rows<Space>::width(space_)),
        tree_(space_, key_of_id{&store_, &space_}) {}
  std::size_t width() const override { return rows<Space>::width(space_); }
  std::size_t size() const override { return tree_.size(); }
  std::size_t stored() const override { return store_.size(); }
  void copy_rows(const id_t* ids, std::size_t n, double* out) const override {
    const std::size_t w = width();
    for (std::size_t i = 0; i < n; ++i) {
      const double* r = store_.row(static_cast<std::size_t>(ids[i]));
      std::copy(r, r + w, out + i * w);
    }
  }

  id_t insert(const double* r, std::size_t n, std::size_t threads) override {
    std::vector<typename Space::scalar> flat(space_.dimension());
    for (std::size_t i = 0; i < n; ++i) {
      try {
        space_.encode(rows<Space>::key(r + i * width(), space_), flat.data());
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument("row " + std::to_string(i) + ": " + e.what());
      }
    }
    const id_t first = store_.append(r, n);
    std::vector<id_t> ids(n);
    for (std::size_t i = 0; i < n; ++i) ids[i] = first + static_cast<id_t>(i);
    tree_.insert(ids, threads);
    return first;
  }

  /// The keys of rows x[0, m), made from each row as it is read: a batch's workers build them
  /// themselves, and nothing of size m is allocated.
  auto keys(const double* x, std::size_t m) const {
    return std::views::iota(std::size_t{0}, m) | std::views::transform([this, x](std::size_t i) {
             return rows<Space>::key(x + i * width(), space_);
           });
  }
  void query(const double* x, std::size_t m, std::size_t k, double eps, double radius,
             std::size_t threads, double* dist, id_t* idx) const override {
    // Each answer goes straight into the numpy arrays from the thread that found it: nothing of
    // size m * k is allocated or copied here.
    const auto q = keys(x, m);
    cknn::batch_nearest(tree_, q, k,
                        [&](std::size_t i, std::span<const cknn::neighbor<id_t, double>> row) {
                          double* d = dist + i * k;
                          id_t* v = idx + i * k;
                          for (std::size_t j = 0; j < row.size(); ++j)
                            d[j] = row[j].distance, v[j] = row[j].value;
                          std::fill(d + row.size(), d + k, std::numeric_limits<double>::infinity());
                          std::fill(v + row.size(), v + k, id_t{-1});
                        },
                        {.threads = threads, .radius = radius, .eps = eps});
  }
  void ball(const double* x, std::size_t m, double r, std::size_t threads,
            std::vector<std::size_t>& offsets, std::vector<id_t>& ids) const override {
    const auto q = keys(x, m);
    std::vector<cknn::neighbor<id_t, double>> values;
    cknn::batch_within(tree_, q, r, offsets, values, threads);
    ids.resize(values.size());
    for (std::size_t i = 0; i < values.size(); ++i) ids[i] = values[i].value;
    for (std::size_t i = 0; i < m; ++i)
      std::sort(ids.begin() + static_cast<std::ptrdiff_t>(offsets[i]),
                ids.begin() + static_cast<std::ptrdiff_t>(offsets[i + 1]));
  }
  std::size_t erase(const id_t* ids, std::size_t n) override {
    return tree_.erase(std::span<const id_t>(ids, n));  // the range erase: descents interleaved
  }
  std::vector<id_t> live_ids() const override {
    std::vector<id_t> ids;
    ids.reserve(tree_.size());
    tree_.for_each([&](id_t id) { ids.push_back(id); });
    std::sort(ids.begin(), ids.end());
    return ids;
  }
  void restore(const double* r, std::size_t n, const id_t* live, std::size_t m) override {
    if (store_.size() != 0) throw std::logic_error("restore: the tree is not empty");
    for (std::size_t i = 0; i < m; ++i)
      if (live[i] < 0 || static_cast<std::size_t>(live[i]) >= n || (i && live[i] <= live[i - 1]))
        throw std::invalid_argument("id " + std::to_string(live[i]) + " at position " +
                                    std::to_string(i) + " is not below " + std::to_string(n) +
                                    " and above the one before it");
    std::vector<typename Space::scalar> flat(space_.dimension());
    for (std::size_t i = 0; i < m; ++i) {
      try {  // checked before anything is stored
        space_.encode(rows<Space>::key(r + static_cast<std::size_t>(live[i]) * width(), space_),
                      flat.data());
      } catch (const std::invalid_argument& e) {
        throw std::invalid_argument("row " + std::to_string(live[i]) + ": " + e.what());
      }
    }
    if (n) store_.append(r, n);
    tree_.insert(std::span<const id_t>(live, m));
  }

 private:
  Space space_;
  row_store store_;
  tree_t tree_;
};

std::unique_ptr<any_tree> make_tree(const std::string& space, std::optional<long> dim,
                                    std::optional<std::pair<double, double>> weights) {
  const bool vector_space = space == "l1" || space == "l2" || space == "linf";
  if (!vector_space && space != "so2" && space != "so3" && space != "se2" && space != "se3")
    throw std::invalid_argument("unknown space '" + space +
                                "' (expected l1, l2, linf, so2, so3, se2 or se3)");
  if (vector_space && !dim) throw std::invalid_argument("space '" + space + "' needs dim=");
  if (!vector_space && dim)
    throw std::invalid_argument("dim= is only for l1, l2 and linf, not '" + space + "'");
  if (weights && space != "se2" && space != "se3")
    throw std::invalid_argument("weights= is only for se2 and se3, not '" + space + "'");
  if (vector_space && *dim < 1)
    throw std::invalid_argument("dim must be >= 1, got " + std::to_string(*dim));
  const auto n = static_cast<std::size_t>(vector_space ? *dim : 0);
  const auto [wp, wr] = weights.value_or(std::pair{1.0, 1.0});
  if (space == "l2" && n == 3) return std::make_unique<tree_of<cknn::l2<3>>>(cknn::l2<3>{});
  if (space == "l1")
    return std::make_unique<tree_of<cknn::l1<Eigen::Dynamic>>>(cknn::l1<Eigen::Dynamic>{n});
  if (space == "l2")
    return std::make_unique<tree_of<cknn::l2<Eigen::Dynamic>>>(cknn::l2<Eigen::Dynamic>{n});
  if (space == "linf")
    return std::make_unique<tree_of<cknn::linf<Eigen::Dynamic>>>(cknn::linf<Eigen::Dynamic>{n});
  if (space == "so2") return std::make_unique<tree_of<cknn::so2<>>>(cknn::so2<>{});
  if (space == "so3") return std::make_unique<tree_of<cknn::so3<>>>(cknn::so3<>{});
  if (space == "se2") return std::make_unique<tree_of<cknn::se2<>>>(cknn::se2<>{wp, wr});
  return std::make_unique<tree_of<cknn::se3<>>>(cknn::se3<>{wp, wr});
}

std::size_t threads_of(int workers) {
  if (workers == -1) return 0;  // every core
  if (workers < 1)
    throw std::invalid_argument("workers must be >= 1 or -1, got " + std::to_string(workers));
  return static_cast<std::size_t>(workers);
}

using rows_array = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// Query rows of x: (d,) -> one row (single = true), (m, d) -> m rows.
struct query_rows {
  rows_array a;
  std::size_t m;
  bool single;
};
query_rows as_rows(const py::object& x, std::size_t d, const char* what) {
  rows_array a;
  try {
    a = rows_array::ensure(x);
  } catch (const py::error_already_set&) {
  }
  if (!a) throw std::invalid_argument(std::string(what) + " must be an array of numbers");
  if (a.ndim() == 1 && static_cast<std::size_t>(a.shape(0)) == d) return {a, 1, true};
  if (a.ndim() == 2 && static_cast<std::size_t>(a.shape(1)) == d)
    return {a, static_cast<std::size_t>(a.shape(0)), false};
  std::string shape = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(a.shape(i));
  shape += a.ndim() == 1 ? ",)" : ")";
  throw std::invalid_argument(std::string(what) + " has shape " + shape + "; expected (" +
                              std::to_string(d) + ",) or (n, " + std::to_string(d) + ")");
}

/// Ids from a Python integer or integer array (0-d or 1-d), each checked to be below `stored`
/// (the ids handed out); raises ValueError otherwise.
py::array_t<id_t, py::array::c_style> checked_ids(const py::object& ids, std::size_t stored) {
  const py::array raw = py::array::ensure(ids);
  if (!raw || (raw.size() > 0 && raw.dtype().kind() != 'i' && raw.dtype().kind() != 'u'))
    throw std::invalid_argument("ids must be an array of integers");
  auto a = py::array_t<id_t, py::array::c_style | py::array::forcecast>::ensure(raw);
  if (a.ndim() > 1) throw std::invalid_argument("ids must be one-dimensional");
  const id_t* p = a.data();
  const auto n = static_cast<std::size_t>(a.size());
  for (std::size_t i = 0; i < n; ++i)
    if (p[i] < 0 || static_cast<std::size_t>(p[i]) >= stored)
      throw std::invalid_argument("id " + std::to_string(p[i]) +
                                  " was never returned by insert (ids are 0.." +
                                  std::to_string(static_cast<id_t>(stored) - 1) + ")");
  return a;
}

class kd_tree_py {
 public:
  kd_tree_py(const std::string& space, std::optional<long> dim,
             std::optional<std::pair<double, double>> weights)
      : tree_(make_tree(space, dim, weights)), space_(space) {
    if (space == "se2" || space == "se3") weights_ = weights.value_or(std::pair{1.0, 1.0});
  }

  py::array_t<id_t> insert(const py::object& points, int workers) {
    const auto r = as_rows(points, tree_->width(), "points");
    const std::size_t threads = threads_of(workers);
    id_t first;
    {
      py::gil_scoped_release free;
      first = r.m ? tree_->insert(r.a.data(), r.m, threads) : static_cast<id_t>(tree_->stored());
    }
    py::array_t<id_t> ids(static_cast<py::ssize_t>(r.m));
    for (std::size_t i = 0; i < r.m; ++i) ids.mutable_data()[i] = first + static_cast<id_t>(i);
    return ids;
  }

  py::tuple query(const py::object& x, long k, double eps, double distance_upper_bound,
                  int workers) const {
    const auto r = as_rows(x, tree_->width(), "x");
    if (k < 1) throw std::invalid_argument("k must be >= 1, got " + std::to_string(k));
    if (!(eps >= 0)) throw std::invalid_argument("eps must be >= 0, got " + std::to_string(eps));
    if (!(distance_upper_bound >= 0))
      throw std::invalid_argument("distance_upper_bound must be >= 0, got " +
                                  std::to_string(distance_upper_bound));
    const std::size_t threads = threads_of(workers);
    const auto kk = static_cast<std::size_t>(k);
    std::vector<py::ssize_t> shape;
    if (!r.single) shape.push_back(static_cast<py::ssize_t>(r.m));
    if (kk > 1) shape.push_back(static_cast<py::ssize_t>(kk));
    py::array_t<double> dist(shape);
    py::array_t<id_t> idx(shape);
    double* dp = dist.mutable_data();
    id_t* ip = idx.mutable_data();
    {
      py::gil_scoped_release free;
      // cKDTree returns neighbours strictly closer than the bound; cknn's radius is inclusive.
      if (distance_upper_bound == 0) {
        std::fill(dp, dp + r.m * kk, std::numeric_limits<double>::infinity());
        std::fill(ip, ip + r.m * kk, id_t{-1});
        tree_->query(r.a.data(), r.m, 0, eps, 0, threads, dp, ip);  // validates the keys
      } else {
        const double radius = std::isinf(distance_upper_bound)
                                  ? distance_upper_bound
                                  : std::nextafter(distance_upper_bound, 0.0);
        tree_->query(r.a.data(), r.m, kk, eps, radius, threads, dp, ip);
      }
    }
    if (shape.empty()) return py::make_tuple(py::float_(dp[0]), py::int_(ip[0]));
    return py::make_tuple(dist, idx);
  }

  py::object query_ball_point(const py::object& x, double r, int workers) const {
    const auto q = as_rows(x, tree_->width(), "x");
    if (!(r >= 0)) throw std::invalid_argument("r must be >= 0, got " + std::to_string(r));
    const std::size_t threads = threads_of(workers);
    std::vector<std::size_t> offsets;
    std::vector<id_t> ids;
    {
      py::gil_scoped_release free;
      tree_->ball(q.a.data(), q.m, r, threads, offsets, ids);
    }
    auto slice = [&](std::size_t i) {
      py::array_t<id_t> a(static_cast<py::ssize_t>(offsets[i + 1] - offsets[i]));
      std::copy(ids.begin() + static_cast<std::ptrdiff_t>(offsets[i]),
                ids.begin() + static_cast<std::ptrdiff_t>(offsets[i + 1]), a.mutable_data());
      return a;
    };
    if (q.single) return slice(0);
    py::list out;
    for (std::size_t i = 0; i < q.m; ++i) out.append(slice(i));
    return out;
  }

  std::size_t erase(const py::object& ids) {
    const auto a = checked_ids(ids, tree_->stored());
    py::gil_scoped_release free;
    return tree_->erase(a.data(), static_cast<std::size_t>(a.size()));
  }

  py::array_t<double> points(const py::object& ids) const {
    const auto a = checked_ids(ids, tree_->stored());
    const auto n = static_cast<std::size_t>(a.size());
    std::vector<py::ssize_t> shape{static_cast<py::ssize_t>(tree_->width())};
    if (a.ndim() == 1) shape.insert(shape.begin(), static_cast<py::ssize_t>(n));
    py::array_t<double> out(shape);
    double* o = out.mutable_data();
    {
      py::gil_scoped_release free;
      tree_->copy_rows(a.data(), n, o);
    }
    return out;
  }

  std::size_t size() const { return tree_->size(); }
  std::size_t dim() const { return tree_->width(); }
  const std::string& space() const { return space_; }
  const std::optional<std::pair<double, double>>& weights() const { return weights_; }

  /// Pickle state: (format, space, dim or None, weights or None, every stored row, live ids).
  py::tuple state() const {
    const std::size_t n = tree_->stored(), w = tree_->width();
    py::array_t<double> all(
        std::vector<py::ssize_t>{static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(w)});
    std::vector<id_t> every(n), live;
    for (std::size_t i = 0; i < n; ++i) every[i] = static_cast<id_t>(i);
    {
      py::gil_scoped_release free;
      tree_->copy_rows(every.data(), n, all.mutable_data());
      live = tree_->live_ids();
    }
    py::array_t<id_t> ids(static_cast<py::ssize_t>(live.size()));
    std::copy(live.begin(), live.end(), ids.mutable_data());
    const bool vector_space = space_ == "l1" || space_ == "l2" || space_ == "linf";
    return py::make_tuple(
        pickle_format, space_, vector_space ? py::object(py::int_(w)) : py::none(),
        weights_ ? py::object(py::make_tuple(weights_->first, weights_->second)) : py::none(), all,
        ids);
  }
  /// The tree a state() describes. Throws: std::invalid_argument (ValueError) for a state of
  /// another format, a space this module does not know, rows of the wrong width, bad ids or rows.
  static kd_tree_py from_state(const py::tuple& t) {
    if (t.size() != 6 || !py::isinstance<py::int_>(t[0]))
      throw std::invalid_argument("not a pickled cknn.KDTree");
    const long format = t[0].cast<long>();
    if (format != pickle_format)
      throw std::invalid_argument("a cknn.KDTree pickled in format " + std::to_string(format) +
                                  "; this cknn reads format " + std::to_string(pickle_format));
    kd_tree_py tree(t[1].cast<std::string>(), t[2].cast<std::optional<long>>(),
                    t[3].cast<std::optional<std::pair<double, double>>>());
    const auto r = rows_array::ensure(t[4]);
    const auto ids = py::array_t<id_t, py::array::c_style | py::array::forcecast>::ensure(t[5]);
    if (!r || r.ndim() != 2 || static_cast<std::size_t>(r.shape(1)) != tree.tree_->width() ||
        !ids || ids.ndim() != 1)
      throw std::invalid_argument("pickled cknn.KDTree: rows or ids of the wrong shape");
    tree.tree_->restore(r.data(), static_cast<std::size_t>(r.shape(0)), ids.data(),
                        static_cast<std::size_t>(ids.size()));
    return tree;
  }

  py::str repr() const {
    py::str r = py::str("KDTree(space={!r}, dim={}, n={}").format(space_, dim(), size());
    if (weights_)
      r = py::str("{}, weights={!r}").format(r, py::make_tuple(weights_->first, weights_->second));
    return py::str("{})").format(r);
  }

 private:
  static constexpr long pickle_format = 1;
  std::unique_ptr<any_tree> tree_;
  std::string space_;
  std::optional<std::pair<double, double>> weights_;  // se2 and se3 only
};

constexpr const char* class_doc = R"doc(Exact nearest-neighbour tree that threads may share.

Values are rows of floats; each inserted row gets an int64 id (0, 1, 2, ... in insertion
order). Every method releases the GIL and may run beside every other from any thread.

Parameters
----------
space : str
    'l1', 'l2' or 'linf' (R^n with that norm; needs `dim`), 'so2' (an angle in radians),
    'so3' (a unit quaternion (qx, qy, qz, qw)), 'se2' ((x, y, theta)) or 'se3'
    ((x, y, z, qx, qy, qz, qw)).
dim : int, optional
    Coordinates per point; required for 'l1', 'l2' and 'linf', refused for the others.
weights : tuple of (float, float), optional
    (position weight, rotation weight) for 'se2' and 'se3' only, default (1.0, 1.0); the
    distance is ``w_p * |dp| + w_r * d_rot``. Both must be positive and finite.

Raises
------
ValueError
    For an unknown space, a missing or non-positive `dim`, `dim` or `weights` given to a space
    that takes none, or a weight that is not positive and finite.

Examples
--------
>>> t = cknn.KDTree('se3', weights=(1.0, 100.0))
>>> ids = t.insert([[0, 0, 0, 0, 0, 0, 1], [1, 0, 0, 0, 0, 0, 1]])
>>> t
KDTree(space='se3', dim=7, n=2, weights=(1.0, 100.0))
>>> t.query([0.75, 0, 0, 0, 0, 0, 1])
(0.25, 1)
)doc";

constexpr const char* init_doc =
    "Makes an empty tree; the class docstring describes the parameters.";

constexpr const char* insert_doc = R"doc(Inserts points and returns their ids.

Into an empty tree the batch is built as one balanced tree (on `workers` threads); into a
non-empty one each point is inserted concurrently with other calls.

Parameters
----------
points : array_like, shape (n, dim) or (dim,)
    The rows to insert (converted to float64).
workers : int, optional
    Threads to use; -1 means every core. Default 1.

Returns
-------
ids : ndarray of int64, shape (n,)
    Consecutive ids, one per row, in row order.

Raises
------
ValueError
    For a wrong shape, NaN or inf coordinates, or a quaternion whose norm is off 1 by more
    than 1e-6 (the message names the row); nothing is inserted then.
)doc";

constexpr const char* query_doc = R"doc(Finds the k nearest points, like cKDTree.query.

Parameters
----------
x : array_like, shape (m, dim) or (dim,)
    The query points.
k : int, optional
    Neighbours per query point, >= 1. Default 1.
eps : float, optional
    Approximation, >= 0: the i-th neighbour returned is within (1 + eps) times the true i-th
    distance. Default 0 (exact).
distance_upper_bound : float, optional
    Only neighbours strictly closer than this are returned. Default inf.
workers : int, optional
    Threads to use; -1 means every core. Default 1. Results do not depend on it.

Returns
-------
distances : float or ndarray of float64
    Sorted ascending; inf where fewer than k neighbours were found. A float for x of shape
    (dim,) and k == 1, shape (k,) for (dim,) and k > 1, (m,) for (m, dim) and k == 1, else
    (m, k).
ids : int or ndarray of int64
    The neighbours' ids, shaped as `distances`; -1 where the distance is inf.

Raises
------
ValueError
    For a wrong shape, a non-finite or invalid query point, k < 1, eps < 0, a negative or NaN
    bound, or an invalid `workers`.
)doc";

constexpr const char* ball_doc = R"doc(Finds every point within distance r (inclusive).

Parameters
----------
x : array_like, shape (m, dim) or (dim,)
    The query points.
r : float
    The radius, >= 0.
workers : int, optional
    Threads to use; -1 means every core. Default 1.

Returns
-------
ids : ndarray of int64, or list of them
    The ids with distance <= r, sorted by id: one array for x of shape (dim,), a list of m
    arrays for (m, dim).

Raises
------
ValueError
    For a wrong shape, an invalid query point, a negative or NaN r, or an invalid `workers`.
)doc";

constexpr const char* erase_doc = R"doc(Removes points from the tree.

Parameters
----------
ids : int or array_like of int, shape (n,)
    Ids returned by `insert`; ids already erased are ignored.

Returns
-------
count : int
    How many of the ids were in the tree (an id given twice counts once).

Raises
------
ValueError
    For non-integer ids or an id never returned by `insert`; nothing is erased then.
)doc";

constexpr const char* points_doc = R"doc(Returns the points stored under the given ids.

The store keeps every inserted row, so erased ids still give their point.

Parameters
----------
ids : int or array_like of int, shape (n,)
    Ids returned by `insert`.

Returns
-------
points : ndarray of float64, shape (dim,) for one id, else (n, dim)
    The rows as inserted (converted to float64), in the order of `ids`.

Raises
------
ValueError
    For non-integer ids or an id never returned by `insert`.
)doc";

constexpr const char* len_doc = R"doc(Number of points in the tree: completed inserts minus erases.

Returns
-------
n : int
)doc";

constexpr const char* repr_doc = R"doc(``KDTree(space=..., dim=..., n=...[, weights=...])``.

Returns
-------
text : str
)doc";

}  // namespace

PYBIND11_MODULE(_cknn, m) {
  m.doc() =
      "Exact, dynamic, thread-safe nearest neighbours over R^n, SO(2), SO(3), SE(2) and "
      "SE(3); the extension behind the package cknn";
  m.attr("__version__") = CKNN_VERSION;
  bind_point_tree(m);
  py::class_<kd_tree_py>(m, "KDTree", class_doc)
      .def(py::init<const std::string&, std::optional<long>,
                    std::optional<std::pair<double, double>>>(),
           py::arg("space"), py::kw_only(), py::arg("dim") = py::none(),
           py::arg("weights") = py::none(), init_doc)
      .def("insert", &kd_tree_py::insert, py::arg("points"), py::arg("workers") = 1, insert_doc)
      .def("query", &kd_tree_py::query, py::arg("x"), py::arg("k") = 1, py::arg("eps") = 0.0,
           py::arg("distance_upper_bound") = std::numeric_limits<double>::infinity(),
           py::arg("workers") = 1, query_doc)
      .def("query_ball_point", &kd_tree_py::query_ball_point, py::arg("x"), py::arg("r"),
           py::arg("workers") = 1, ball_doc)
      .def("erase", &kd_tree_py::erase, py::arg("ids"), erase_doc)
      .def("points", &kd_tree_py::points, py::arg("ids"), points_doc)
      .def("__len__", &kd_tree_py::size, len_doc)
      .def("__repr__", &kd_tree_py::repr, repr_doc)
      .def(py::pickle([](const kd_tree_py& t) { return t.state(); },
                      [](const py::tuple& t) { return kd_tree_py::from_state(t); }))
      .def_property_readonly("dim", &kd_tree_py::dim,
                             "int: coordinates per point (R^n: dim; so2 1, so3 4, se2 3, se3 7).")
      .def_property_readonly("space", &kd_tree_py::space,
                             "str: the space's name, as given to the constructor.")
      .def_property_readonly("weights", &kd_tree_py::weights,
                             "tuple of (float, float) or None: (position, rotation) weights for "
                             "'se2' and 'se3', None for the other spaces.");
}
