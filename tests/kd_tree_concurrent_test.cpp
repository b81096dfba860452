// SPDX-License-Identifier: BSD-3-Clause
// kd_tree against brute force under the concurrent policy: every space, and SE(3) with leaves of
// 2 and 32 as well as the suite's 8.
#include "kd_tree_vs_brute_force.hpp"

namespace cknn_test {
using concurrent_configs = configs<cknn::concurrent, config<cknn::se3<>, cknn::concurrent, 2>,
                                   config<cknn::se3<>, cknn::concurrent, 32>>;
INSTANTIATE_TYPED_TEST_SUITE_P(concurrent, kd_tree_vs_brute_force, concurrent_configs);
}  // namespace cknn_test
