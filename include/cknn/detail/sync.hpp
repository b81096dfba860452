#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/sync.hpp -- the synchronisation primitives the three policies are built from.
//
// `cell<T, Atomic>` is a value that is either a `std::atomic<T>` (concurrent policy) or a plain
// `T` (locked and single_thread policies) behind one interface, so that the kd-tree algorithm is
// written once and every memory order is spelled at the call site even where it compiles away.
// `spin_lock` is the per-leaf insert lock of the concurrent policy (test-and-test-and-set);
// `no_lock` stands in for it elsewhere.
//
// Thread contract: `cell<T, true>` and `spin_lock` are safe to use from any number of threads;
// `cell<T, false>` and `no_lock` are not (callers serialise through an outer lock or use one
// thread).
//
//   detail::cell<double, true> lo{1.0};
//   lo.lower(0.5);                                   // CAS-min, relaxed
//   double v = lo.load(std::memory_order_relaxed);
#include <atomic>
#include <cstdint>
#include <thread>

#if defined(__x86_64__) || defined(__i386__)
#include <immintrin.h>
#endif

namespace cknn::detail {

/// Size of a cache line, used to keep hot shared counters apart. A constant because
/// `std::hardware_destructive_interference_size` is missing from libstdc++ 12 under clang 14.
inline constexpr std::size_t cache_line = 64;

/// One pause of a spin-wait loop: tells the core that it is spinning (x86 `pause`, else a yield).
inline void cpu_relax() noexcept {
#if defined(__x86_64__) || defined(__i386__)
  _mm_pause();
#else
  std::this_thread::yield();
#endif
}

/// Asks for the cache line at p ahead of its load (a hint: no effect on what any load returns,
/// and none where the compiler has no prefetch builtin).
inline void prefetch(const void* p) noexcept {
#if defined(__GNUC__) || defined(__clang__)
  __builtin_prefetch(p);
#else
  (void)p;
#endif
}

template <class T, bool Atomic>
class cell;

/// Atomic form. `lower`/`raise` are monotone CAS loops: the stored value only ever moves down
/// (lower) or up (raise), so a reader that sees a value sees one at least as wide as any region it
/// has synchronised with. They are relaxed: their results are published by the release store that
/// follows them in the same thread ([leaf.publish] / [branch.publish] in detail/kd/insert.hpp).
template <class T>
class cell<T, true> {
 public:
  cell() noexcept = default;
  explicit cell(T v) noexcept : v_(v) {}
  cell(const cell&) = delete;
  cell& operator=(const cell&) = delete;

  T load(std::memory_order order) const noexcept { return v_.load(order); }
  void store(T v, std::memory_order order) noexcept { v_.store(v, order); }

  /// v_ = min(v_, v); relaxed (see class comment).
  void lower(T v) noexcept {
    T cur = v_.load(std::memory_order_relaxed);
    while (v < cur && !v_.compare_exchange_weak(cur, v, std::memory_order_relaxed,
                                                std::memory_order_relaxed)) {
    }
  }
  /// v_ = max(v_, v); relaxed (see class comment).
  void raise(T v) noexcept {
    T cur = v_.load(std::memory_order_relaxed);
    while (cur < v && !v_.compare_exchange_weak(cur, v, std::memory_order_relaxed,
                                                std::memory_order_relaxed)) {
    }
  }
  /// Atomic exchange; the caller names the order.
  T exchange(T v, std::memory_order order) noexcept { return v_.exchange(v, order); }
  /// Atomic increment; the caller names the order.
  T fetch_add(T d, std::memory_order order) noexcept { return v_.fetch_add(d, order); }
  /// Atomic decrement; the caller names the order.
  T fetch_sub(T d, std::memory_order order) noexcept { return v_.fetch_sub(d, order); }

 private:
  std::atomic<T> v_{};
};

/// Plain form: the memory orders are accepted and ignored, because an outer lock (locked policy)
/// or a single thread (single_thread policy) already orders every access.
template <class T>
class cell<T, false> {
 public:
  cell() noexcept = default;
  explicit cell(T v) noexcept : v_(v) {}
  cell(const cell&) = delete;
  cell& operator=(const cell&) = delete;

  T load(std::memory_order) const noexcept { return v_; }
  void store(T v, std::memory_order) noexcept { v_ = v; }
  void lower(T v) noexcept {
    if (v < v_) v_ = v;
  }
  void raise(T v) noexcept {
    if (v_ < v) v_ = v;
  }
  T exchange(T v, std::memory_order) noexcept {
    T old = v_;
    v_ = v;
    return old;
  }
  T fetch_add(T d, std::memory_order) noexcept {
    T old = v_;
    v_ += d;
    return old;
  }
  T fetch_sub(T d, std::memory_order) noexcept {
    T old = v_;
    v_ -= d;
    return old;
  }

 private:
  T v_{};
};

/// Test-and-test-and-set spin lock: `try_lock` is one exchange (acquire on success); waiters
/// spin on a relaxed load with `cpu_relax` so that they do not bounce the line while it is held.
/// Used for the per-leaf insert lock of the concurrent policy, where the critical section is a
/// handful of stores (append) or one leaf split, and contention is rare (paper Lemma 4).
class spin_lock {
 public:
  bool try_lock() noexcept {
    // [lock.acquire] acquire: the holder sees every write of the previous holder, which released
    // in unlock(); pairs with [lock.release].
    return !locked_.load(
               std::memory_order_relaxed) &&  // relaxed: only a hint, the exchange decides
           !locked_.exchange(true, std::memory_order_acquire);
  }
  void lock() noexcept {
    while (!try_lock()) {
      // relaxed: spinning only waits for a change; the acquire is in try_lock.
      while (locked_.load(std::memory_order_relaxed)) cpu_relax();
    }
  }
  /// [lock.release] release: publishes the critical section to the next holder; pairs with
  /// [lock.acquire].
  void unlock() noexcept { locked_.store(false, std::memory_order_release); }

 private:
  std::atomic<bool> locked_{false};
};

/// The lock of the locked and single_thread policies' leaves: there is nothing to exclude, because
/// the whole tree is already exclusive to the inserting thread.
struct no_lock {
  static constexpr bool try_lock() noexcept { return true; }
  static constexpr void lock() noexcept {}
  static constexpr void unlock() noexcept {}
};

}  // namespace cknn::detail
