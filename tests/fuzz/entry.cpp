// SPDX-License-Identifier: BSD-3-Clause
// The operation fuzzer's entry point: the first byte of an input chooses the space (see
// fuzz_ops.hpp for the rest). Linked with libFuzzer (fuzz_ops) or with replay.cpp's main
// (fuzz_ops_replay).
#include "fuzz_ops.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace cknn_fuzz;
  reader r{data, size};
  using run_fn = void (*)(reader);
  static constexpr run_fn runs[space_count] = {run_l1,  run_l2,  run_linf, run_lp3, run_l2_dynamic,
                                               run_so2, run_so3, run_se2,  run_se3, run_so3_l2};
  runs[r.byte() % space_count](r);
  return 0;
}
