// SPDX-License-Identifier: BSD-3-Clause
// bench/bench_so3.cpp -- uniformly random rotations in SO(3).
#include "suite.hpp"

namespace cknn_bench {

void run_so3(const options& opt, results& res) {
  const std::size_t data =
      opt.sizes.empty() ? 0 : *std::max_element(opt.sizes.begin(), opt.sizes.end());
  const workload<so3_keys> w(data, opt.query_pool, opt.seed + 1);
  run_suite(opt, res, "so3", w, false,
            [](run_context&, const oracle&, std::size_t, std::size_t) {});
}

}  // namespace cknn_bench
