// SPDX-License-Identifier: BSD-3-Clause
// bench/bench_r3.cpp -- uniform keys in the unit cube of R^3; adds nanoflann (dynamic, behind the
// bench's rwlock, and static, built once) and FLANN (static), which only search R^n.
#include "flann_peer.hpp"
#include "suite.hpp"

namespace cknn_bench {

void run_r3(const options& opt, results& res) {
  const std::size_t data =
      opt.sizes.empty() ? 0 : *std::max_element(opt.sizes.begin(), opt.sizes.end());
  const workload<r3_keys> w(data, opt.query_pool, opt.seed);
  using W = workload<r3_keys>;
  run_suite(opt, res, "r3", w, false,
            [&](run_context& ctx, const oracle& o, std::size_t n, std::size_t t) {
              maybe_run<rw_locked<nanoflann_dynamic<W>>>(ctx, "nanoflann-dynamic",
                                                         locking::bench_lock, w, o, n, t, false);
              maybe_run<nanoflann_static<W>>(ctx, "nanoflann-static", locking::static_index, w, o,
                                             n, t, false);
              maybe_run<flann_static<W>>(ctx, "flann-static", locking::static_index, w, o, n, t,
                                         false);
            });
}

}  // namespace cknn_bench
