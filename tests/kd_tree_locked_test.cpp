// SPDX-License-Identifier: BSD-3-Clause
// kd_tree against brute force under the locked policy: every space.
#include "kd_tree_vs_brute_force.hpp"

namespace cknn_test {
using locked_configs = configs<cknn::locked>;
INSTANTIATE_TYPED_TEST_SUITE_P(locked, kd_tree_vs_brute_force, locked_configs);
}  // namespace cknn_test
