#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/planner/nn_direct.hpp -- nn_index over a structure that is thread-safe by itself (cknn's
// concurrent kd_tree and linear, or any structure with their insert/nearest/within/size calls on
// node* values keyed by node_key): no outer lock, so the lock wait it reports is always zero. This
// is how a structure from outside the planner library plugs in (prrt_options::make_nn).
//
//   opt.make_nn = [](cknn::planner::metric_weights w) {
//     return std::make_unique<cknn::planner::direct_index<my_tree<node*, space_t, node_key>>>(w);
//     };
#include <cknn/cartesian.hpp>

#include "cknn/planner/nn_index.hpp"

namespace cknn::planner {

using space_t = cknn::se3<>;

inline space_t make_space(metric_weights w) { return space_t{w.position, w.rotation}; }

template <class Tree>
class direct_index final : public nn_index {
 public:
  explicit direct_index(metric_weights w) : tree_(make_space(w), node_key{}) {}
  void insert(node* n, std::int64_t&) override { tree_.insert(n); }
  nn_neighbor nearest(const se3_key& key, std::int64_t&) const override {
    return *tree_.nearest(key);
  }
  void nearest_k(const se3_key& key, std::size_t k, std::vector<nn_neighbor>& out,
                 std::int64_t&) const override {
    tree_.nearest(key, k, out);
  }
  void nearest_r(const se3_key& key, double radius, std::vector<nn_neighbor>& out,
                 std::int64_t&) const override {
    tree_.within(key, radius, out);
  }
  void nearest_k_within(const se3_key& key, std::size_t k, double radius,
                        std::vector<nn_neighbor>& out, std::int64_t& wait) const override {
    if constexpr (requires { tree_.nearest(key, k, radius, out); })
      tree_.nearest(key, k, radius, out);
    else
      nn_index::nearest_k_within(key, k, radius, out, wait);
  }
  std::size_t size() const override { return tree_.size(); }

 private:
  Tree tree_;
};

}  // namespace cknn::planner
