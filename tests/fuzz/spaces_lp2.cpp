// SPDX-License-Identifier: BSD-3-Clause
// Two of the operation fuzzer's spaces, instantiated under every policy and leaf size (one
// source per pair of spaces, so that they compile in parallel).
#include "fuzz_ops.hpp"

namespace cknn_fuzz {
void run_linf(reader r) { run_space<cknn::linf<3>>(r); }
void run_lp3(reader r) { run_space<cknn::lp<3, 3>>(r); }
}  // namespace cknn_fuzz
