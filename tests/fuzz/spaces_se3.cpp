// SPDX-License-Identifier: BSD-3-Clause
// Two of the operation fuzzer's spaces, instantiated under every policy and leaf size (one
// source per pair of spaces, so that they compile in parallel).
#include "fuzz_ops.hpp"

namespace cknn_fuzz {
void run_se3(reader r) { run_space<cknn::se3<>>(r); }
void run_so3_l2(reader r) { run_space<cknn::cartesian<cknn::so3<>, cknn::l2<2>>>(r); }
}  // namespace cknn_fuzz
