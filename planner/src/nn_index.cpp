// SPDX-License-Identifier: BSD-3-Clause
// The run-time choice of nearest-neighbour structure (see nn_index.hpp).
#include "cknn/planner/nn_index.hpp"

#include "cknn/planner/nn_direct.hpp"
#include "timing.hpp"

#include <ompl/datastructures/NearestNeighborsGNAT.h>

#include <atomic>
#include <cknn/cknn.hpp>
#include <mutex>
#include <optional>
#include <shared_mutex>
#include <stdexcept>
#include <type_traits>

namespace cknn::planner {

namespace {

/// A single-threaded structure behind a reader/writer lock; lock waits are timed. SharedQueries:
/// queries take the lock shared (they may overlap); otherwise every call takes it exclusively.
template <class Tree, bool SharedQueries = true>
class rw_locked_index final : public nn_index {
  using query_lock = std::conditional_t<SharedQueries, std::shared_lock<std::shared_mutex>,
                                        std::unique_lock<std::shared_mutex>>;

 public:
  explicit rw_locked_index(metric_weights w) : tree_(make_space(w), node_key{}) {}
  void insert(node* n, std::int64_t& wait) override {
    const auto guard = timing::lock_timed<std::unique_lock<std::shared_mutex>>(mutex_, wait);
    tree_.insert(n);
    // [size.count] relaxed: a statistic for k = ceil(k_rrt ln n) and progress; publishes nothing.
    size_.fetch_add(1, std::memory_order_relaxed);
  }
  nn_neighbor nearest(const se3_key& key, std::int64_t& wait) const override {
    const auto guard = timing::lock_timed<query_lock>(mutex_, wait);
    return *tree_.nearest(key);
  }
  void nearest_k(const se3_key& key, std::size_t k, std::vector<nn_neighbor>& out,
                 std::int64_t& wait) const override {
    const auto guard = timing::lock_timed<query_lock>(mutex_, wait);
    tree_.nearest(key, k, out);
  }
  void nearest_r(const se3_key& key, double radius, std::vector<nn_neighbor>& out,
                 std::int64_t& wait) const override {
    const auto guard = timing::lock_timed<query_lock>(mutex_, wait);
    tree_.within(key, radius, out);
  }
  void nearest_k_within(const se3_key& key, std::size_t k, double radius,
                        std::vector<nn_neighbor>& out, std::int64_t& wait) const override {
    if constexpr (requires { tree_.nearest(key, k, radius, out); }) {
      const auto guard = timing::lock_timed<query_lock>(mutex_, wait);
      tree_.nearest(key, k, radius, out);
    } else {
      nn_index::nearest_k_within(key, k, radius, out, wait);
    }
  }
  /// Lock-free, so that reading n for k does not queue behind inserts.
  std::size_t size() const override {
    return size_.load(std::memory_order_relaxed);
  }  // [size.count]

 private:
  mutable std::shared_mutex mutex_;
  Tree tree_;                         // guarded by mutex_
  std::atomic<std::size_t> size_{0};  // [size.count] completed inserts
};

/// OMPL's GNAT with the interface of a cknn structure. Not thread-safe at all: even its const
/// queries write a member (`mutable offset_`, advanced by every nearestK), so they may not share
/// a lock either (ThreadSanitizer reports the race).
class gnat_tree {
 public:
  gnat_tree(space_t space, node_key key) : space_(std::move(space)) {
    gnat_.setDistanceFunction(
        [s = space_, key](node* const& a, node* const& b) { return s.distance(key(a), key(b)); });
  }
  void insert(node* n) { gnat_.add(n); }
  std::optional<nn_neighbor> nearest(const se3_key& key) const {
    node query = query_node(key);
    node* found = gnat_.nearest(&query);
    return nn_neighbor{found, space_.distance(key, node_key{}(found))};
  }
  void nearest(const se3_key& key, std::size_t k, std::vector<nn_neighbor>& out) const {
    node query = query_node(key);
    std::vector<node*> found;
    gnat_.nearestK(&query, k, found);
    fill(key, found, out);
  }
  void within(const se3_key& key, double radius, std::vector<nn_neighbor>& out) const {
    node query = query_node(key);
    std::vector<node*> found;
    gnat_.nearestR(&query, radius, found);
    fill(key, found, out);
  }
  std::size_t size() const { return gnat_.size(); }

 private:
  static node query_node(const se3_key& key) {
    return node(pose{std::get<0>(key), std::get<1>(key)}, false);
  }
  void fill(const se3_key& key, const std::vector<node*>& found,
            std::vector<nn_neighbor>& out) const {
    out.clear();
    for (node* n : found)
      out.push_back({n, space_.distance(key, node_key{}(n))});  // GNAT sorts them
  }
  space_t space_;
  ompl::NearestNeighborsGNAT<node*> gnat_;
};

}  // namespace

std::vector<std::string> nn_index_names() { return {"cknn", "cknn-locked", "linear", "gnat"}; }

std::unique_ptr<nn_index> make_nn_index(const std::string& name, metric_weights w) {
  if (name == "cknn")
    return std::make_unique<direct_index<cknn::kd_tree<node*, space_t, node_key>>>(w);
  if (name == "cknn-locked")
    return std::make_unique<
        rw_locked_index<cknn::kd_tree<node*, space_t, node_key, cknn::single_thread>>>(w);
  if (name == "linear")
    return std::make_unique<direct_index<cknn::linear<node*, space_t, node_key>>>(w);
  if (name == "gnat") return std::make_unique<rw_locked_index<gnat_tree, false>>(w);
  std::string list;
  for (const auto& n : nn_index_names()) list += (list.empty() ? "" : ", ") + n;
  throw std::invalid_argument("unknown nearest-neighbour structure '" + name + "' (choose one of " +
                              list + ")");
}

}  // namespace cknn::planner
