// SPDX-License-Identifier: BSD-3-Clause
// Two of the operation fuzzer's spaces, instantiated under every policy and leaf size (one
// source per pair of spaces, so that they compile in parallel).
#include "fuzz_ops.hpp"

namespace cknn_fuzz {
void run_so3(reader r) { run_space<cknn::so3<>>(r); }
void run_se2(reader r) { run_space<cknn::se2<>>(r); }
}  // namespace cknn_fuzz
