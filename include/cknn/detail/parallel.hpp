#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/parallel.hpp -- run work on a few threads: the fork-join helper behind bulk
// insert and batch queries.
//
// `parallel_chunks(threads, n, f)` splits [0, n) into blocks that `threads` workers (the caller
// and threads - 1 std::threads started for the call) take in turn from a shared atomic counter,
// so uneven blocks (clustered queries) balance. Threads are started per call rather than kept in a
// pool: starting one costs tens of microseconds, which callers avoid by passing threads = 1 for
// small work, and a header-only library then owns no global state and no dependency (TBB).
// The first exception a worker throws is rethrown in the caller once every worker has stopped;
// blocks not yet started are skipped.
// Thread contract: f must be safe to call from several threads at once on disjoint blocks.
//
//   detail::parallel_chunks(4, queries.size(), [&](std::size_t b, std::size_t e) { ... });
#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace cknn::detail {

/// The number of threads a `threads` argument asks for: 0 means every hardware thread.
inline std::size_t thread_count(std::size_t threads) noexcept {
  if (threads != 0) return threads;
  return std::max<std::size_t>(1, std::thread::hardware_concurrency());
}

/// Calls f(begin, end) on blocks covering [0, n) once each, from up to `threads` threads (0: every
/// hardware thread; fewer where threads cannot be started). Blocks hold at least `grain` indices.
/// Throws: the first exception f threw.
template <class F>
void parallel_chunks(std::size_t threads, std::size_t n, std::size_t grain, F&& f) {
  threads = std::min(thread_count(threads),
                     std::max<std::size_t>(1, n / std::max<std::size_t>(1, grain)));
  if (threads <= 1) {
    if (n) f(std::size_t{0}, n);
    return;
  }
  // About 8 blocks per thread: enough to balance, few enough that the counter stays cold.
  const std::size_t block = std::max(grain, (n + 8 * threads - 1) / (8 * threads));
  std::atomic<std::size_t> next{0};  // [work.next] relaxed: hands out blocks; results are joined
  std::atomic<bool> failed{false};   // relaxed: only stops handing out blocks early
  std::exception_ptr error;
  std::mutex error_lock;
  auto work = [&] {
    try {
      for (;;) {
        if (failed.load(std::memory_order_relaxed)) return;
        const std::size_t b = next.fetch_add(block, std::memory_order_relaxed);
        if (b >= n) return;
        f(b, std::min(n, b + block));
      }
    } catch (...) {
      const std::lock_guard guard(error_lock);
      if (!error) error = std::current_exception();
      failed.store(true, std::memory_order_relaxed);
    }
  };
  std::vector<std::thread> pool;
  pool.reserve(threads - 1);
  try {
    for (std::size_t t = 1; t < threads; ++t) pool.emplace_back(work);
  } catch (...) {  // fewer threads than asked: the ones started and the caller do the work
  }
  work();
  for (auto& t : pool) t.join();  // join: every worker's writes happen before the return
  if (error) std::rethrow_exception(error);
}

}  // namespace cknn::detail
