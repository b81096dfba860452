// SPDX-License-Identifier: BSD-3-Clause
// kd_tree against brute force under the single_thread policy: every space.
#include "kd_tree_vs_brute_force.hpp"

namespace cknn_test {
using single_thread_configs = configs<cknn::single_thread>;
INSTANTIATE_TYPED_TEST_SUITE_P(single_thread, kd_tree_vs_brute_force, single_thread_configs);
}  // namespace cknn_test
