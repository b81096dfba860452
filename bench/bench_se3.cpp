// SPDX-License-Identifier: BSD-3-Clause
// bench/bench_se3.cpp -- SE(3), the paper's setting: position uniform in [-250, 250]^3, rotation
// weight 100. Serves both the static SE(3) workload and the planner-like loop, which inserts the
// same keys and draws its samples from the query keys (so it needs as many of them as steps).
// Also the same two in OMPL's default SE(3) scaling ("se3-unit", "planner-unit").
#include "suite.hpp"

namespace cknn_bench {

void run_se3(const options& opt, results& res) {
  const std::size_t data =
      opt.sizes.empty() ? 0 : *std::max_element(opt.sizes.begin(), opt.sizes.end());
  const bool planner = opt.wants_workload("planner");
  const workload<se3_keys> w(data, planner ? std::max(opt.query_pool, data) : opt.query_pool,
                             opt.seed + 2);
  auto none = [](run_context&, const oracle&, std::size_t, std::size_t) {};
  if (opt.wants_workload("se3")) run_suite(opt, res, "se3", w, false, none);
  if (planner) {
    options p = opt;
    p.sizes = opt.planner_sizes();
    run_suite(p, res, "planner", w, true, none);
  }
  // OMPL's default SE(3) scaling (unit workspace, rotation weight 1), static and in the loop.
  const bool unit_planner = opt.wants_workload("planner-unit");
  if (!opt.wants_workload("se3-unit") && !unit_planner) return;
  const workload<se3_unit_keys> u(
      data, unit_planner ? std::max(opt.query_pool, data) : opt.query_pool, opt.seed + 3);
  if (opt.wants_workload("se3-unit")) run_suite(opt, res, "se3-unit", u, false, none);
  if (unit_planner) {
    options p = opt;
    p.sizes = opt.planner_sizes();
    run_suite(p, res, "planner-unit", u, true, none);
  }
}

}  // namespace cknn_bench
