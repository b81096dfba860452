#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/planner/nn_index.hpp -- the nearest-neighbour structure PRRT* shares, chosen at run time.
//
// One interface over the structures the paper compares (its Figs. 4-5):
//   cknn         cknn::kd_tree, concurrent policy: wait-free queries, per-leaf spin-locked inserts
//   cknn-locked  cknn::kd_tree behind a std::shared_mutex (insert exclusive, queries shared) -- the
//                same arrangement as cknn's `locked` policy, but with the lock held here so that
//                the time spent waiting for it can be measured
//   linear       cknn::linear, concurrent policy: brute force, wait-free scans
//   gnat         OMPL's NearestNeighborsGNAT behind a mutex taken exclusively by every call (its
//                const queries write a mutable member, so they cannot share a reader lock)
// Other structures plug in through prrt_options::make_nn (nn_direct.hpp); cknn-plan adds the
// paper's point-per-node lock-free kd-tree that way (--nn lockfree).
// Every query returns exact distances in the planner's SE(3) metric, nearest first.
// Thread contract: insert and all queries may overlap from any threads. Each call adds the time it
// spent waiting for a lock (zero for the lock-free and wait-free structures) to `lock_wait_ns`.
//
//   auto nn = cknn::planner::make_nn_index("cknn", {1.0, 100.0});
//   std::int64_t wait = 0;
//   nn->insert(root, wait);
//   auto best = nn->nearest(key, wait);
#include <cknn/neighbor.hpp>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "cknn/planner/collision.hpp"
#include "cknn/planner/tree.hpp"

namespace cknn::planner {

using nn_neighbor = cknn::neighbor<node*, double>;

class nn_index {
 public:
  virtual ~nn_index() = default;
  virtual void insert(node* n, std::int64_t& lock_wait_ns) = 0;
  /// The nearest node; the structure must not be empty.
  virtual nn_neighbor nearest(const se3_key& key, std::int64_t& lock_wait_ns) const = 0;
  /// The k nearest nodes, sorted, into out.
  virtual void nearest_k(const se3_key& key, std::size_t k, std::vector<nn_neighbor>& out,
                         std::int64_t& lock_wait_ns) const = 0;
  /// Every node within radius, sorted, into out.
  virtual void nearest_r(const se3_key& key, double radius, std::vector<nn_neighbor>& out,
                         std::int64_t& lock_wait_ns) const = 0;
  /// The k nearest nodes at distance <= radius, sorted, into out. By default every node within
  /// radius, cut to the k nearest; a structure with a ranged k-nearest query answers directly.
  virtual void nearest_k_within(const se3_key& key, std::size_t k, double radius,
                                std::vector<nn_neighbor>& out, std::int64_t& lock_wait_ns) const {
    nearest_r(key, radius, out, lock_wait_ns);
    if (out.size() > k) out.resize(k);
  }
  virtual std::size_t size() const = 0;
};

/// The names make_nn_index accepts, in a fixed order.
std::vector<std::string> nn_index_names();

/// Throws: std::invalid_argument naming the structure and listing the accepted names.
std::unique_ptr<nn_index> make_nn_index(const std::string& name, metric_weights w);

}  // namespace cknn::planner
