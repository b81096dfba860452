#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// bench/timing.hpp -- the bench's clock and the summary of repeated timings: elapsed nanoseconds
// on std::chrono::steady_clock (as a double, the unit every row reports) and the median of a set
// of samples. The planner library has its own (planner/src/timing.hpp): it must not depend on
// bench/.
// Thread contract: every function is safe from any thread.
#include <algorithm>
#include <chrono>
#include <vector>

namespace cknn_bench {

using clock_type = std::chrono::steady_clock;

/// Nanoseconds from t0 to now (whole nanoseconds, as a double).
inline double ns_since(clock_type::time_point t0) {
  return double(
      std::chrono::duration_cast<std::chrono::nanoseconds>(clock_type::now() - t0).count());
}

/// The upper median of v (the element at index size / 2 once sorted); 0 for an empty v.
inline double median_of(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0 : v[v.size() / 2];
}

}  // namespace cknn_bench
