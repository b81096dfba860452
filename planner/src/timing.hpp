#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// The planner library's clock: elapsed nanoseconds on std::chrono::steady_clock, a scoped timer
// that adds its lifetime to a counter, and a lock acquisition that adds its wait to one. Private
// to planner/src (the statistics in prrt_star.hpp's time_split are its only consumers).
// Thread contract: every function is safe from any thread; a counter passed in is the caller's
// own (plain, not atomic).
#include <chrono>
#include <cstdint>

namespace cknn::planner::timing {

using clock_type = std::chrono::steady_clock;

/// Whole nanoseconds from t0 to now.
inline std::int64_t ns_since(clock_type::time_point t0) {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(clock_type::now() - t0).count();
}

/// Adds the nanoseconds from its construction to its destruction to `sink`.
class scoped_timer {
 public:
  explicit scoped_timer(std::int64_t& sink) : sink_(sink), start_(clock_type::now()) {}
  scoped_timer(const scoped_timer&) = delete;
  scoped_timer& operator=(const scoped_timer&) = delete;
  ~scoped_timer() { sink_ += ns_since(start_); }

 private:
  std::int64_t& sink_;
  clock_type::time_point start_;
};

/// Constructs Lock on `mutex` (blocking until it is held) and adds the nanoseconds that took to
/// `wait`.
template <class Lock, class Mutex>
Lock lock_timed(Mutex& mutex, std::int64_t& wait) {
  const auto t0 = clock_type::now();
  Lock lock(mutex);
  wait += ns_since(t0);
  return lock;
}

}  // namespace cknn::planner::timing
