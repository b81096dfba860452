// SPDX-License-Identifier: BSD-3-Clause
// Two of the operation fuzzer's spaces, instantiated under every policy and leaf size (one
// source per pair of spaces, so that they compile in parallel).
#include "fuzz_ops.hpp"

namespace cknn_fuzz {
void run_l1(reader r) { run_space<cknn::l1<3>>(r); }
void run_l2(reader r) { run_space<cknn::l2<3>>(r); }
}  // namespace cknn_fuzz
