// SPDX-License-Identifier: BSD-3-Clause
// cknn-plan --nn lockfree: the paper's point-per-node lock-free kd-tree
// (baselines/lockfree_kd_tree.hpp), plugged into PRRT* through prrt_options::make_nn. Its own
// translation unit so that the compile option in CMakeLists.txt touches nothing else.
#include <cknn/planner/nn_direct.hpp>
#include <lockfree_kd_tree.hpp>

#include "nn_lockfree.hpp"

namespace cknn::planner {

std::unique_ptr<nn_index> make_lockfree_index(metric_weights w) {
  return std::make_unique<direct_index<cknn_baselines::lockfree_kd_tree<node*, space_t, node_key>>>(
      w);
}

}  // namespace cknn::planner
