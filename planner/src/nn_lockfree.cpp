// --nn lockfree: the paper's point-per-node lock-free kd-tree (baselines/lockfree_kd_tree.hpp).
// Its own translation unit so that the compile option below touches nothing else.
#include <lockfree_kd_tree.hpp>

#include "nn_direct.hpp"

namespace cknn::planner {

std::unique_ptr<nn_index> make_lockfree_index(metric_weights w) {
  return std::make_unique<direct_index<cknn_baselines::lockfree_kd_tree<node*, space_t, node_key>>>(w);
}

}  // namespace cknn::planner
