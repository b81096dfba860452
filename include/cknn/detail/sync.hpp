#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/sync.hpp -- the synchronisation primitives the three policies are built from.
//
// `cell<T, Atomics>` is a value that is either an atomic (concurrent policy: `std_atomics`) or a
// plain `T` (locked and single_thread policies: `no_atomics`) behind one interface, so that the
// kd-tree algorithm is written once and every memory order is spelled at the call site even where
// it compiles away. An *atomics* type names where the atomic operations come from: `atomic<T>`,
// `fence(order)`, `relax()` (one pause of a spin-wait) and `thread_slot()` (a small number that
// spreads threads over counters). The library uses `std_atomics`; a model checker's test policy
// substitutes its own, so that the same algorithm runs under its memory model.
// `spin_lock` is the per-leaf insert lock of the concurrent policy (test-and-test-and-set);
// `no_lock` stands in for it elsewhere.
//
// Thread contract: `cell<T, std_atomics>` and `spin_lock` are safe to use from any number of
// threads; `cell<T, no_atomics>` and `no_lock` are not (callers serialise through an outer lock or
// use one thread).
//
//   detail::cell<double, std_atomics> lo{1.0};
//   lo.lower(0.5);                                   // CAS-min, relaxed
//   double v = lo.load(std::memory_order_relaxed);
#include <atomic>
#include <cstddef>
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

/// The library's atomics: std::atomic and std::atomic_thread_fence.
struct std_atomics {
  template <class T>
  using atomic = std::atomic<T>;
  static void fence(std::memory_order order) noexcept { std::atomic_thread_fence(order); }
  static void relax() noexcept { cpu_relax(); }
  /// This thread's number, handed out round-robin at its first call (any assignment is correct).
  static std::size_t thread_slot() noexcept {
    static std::atomic<std::size_t> next{0};
    // relaxed: only spreads threads; nothing is published through it.
    thread_local const std::size_t mine = next.fetch_add(1, std::memory_order_relaxed);
    return mine;
  }
};

/// No atomics: cells are plain values (an outer lock or a single thread orders every access).
struct no_atomics {
  static void fence(std::memory_order) noexcept {}
  static void relax() noexcept { cpu_relax(); }
  static std::size_t thread_slot() noexcept { return 0; }
};

template <class T, class Atomics>
class cell;

/// Atomic form. `lower`/`raise` are monotone CAS loops: the stored value only ever moves down
/// (lower) or up (raise), so a reader that sees a value sees one at least as wide as any region it
/// has synchronised with. They are relaxed: their results are published by the release store that
/// follows them in the same thread ([leaf.publish] / [branch.publish] in detail/kd/insert.hpp).
template <class T, class Atomics>
class cell {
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
  typename Atomics::template atomic<T> v_{};
};

/// Plain form: the memory orders are accepted and ignored, because an outer lock (locked policy)
/// or a single thread (single_thread policy) already orders every access.
template <class T>
class cell<T, no_atomics> {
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
/// spin on a relaxed load with `Atomics::relax` so that they do not bounce the line while it is
/// held. Used for the per-leaf insert lock of the concurrent policy, where the critical section is
/// a handful of stores (append) or one leaf split, and contention is rare (paper Lemma 4).
template <class Atomics = std_atomics>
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
      while (locked_.load(std::memory_order_relaxed)) Atomics::relax();
    }
  }
  /// [lock.release] release: publishes the critical section to the next holder; pairs with
  /// [lock.acquire].
  void unlock() noexcept { locked_.store(false, std::memory_order_release); }

 private:
  typename Atomics::template atomic<bool> locked_{false};
};

/// Where the tree reads or writes plain (non-atomic) node memory that other threads may reach:
/// slots, bodies, headers and link contexts, each access reported as the range it touches. The
/// library reports to nobody; a model checker's test policy records each access, so that a read
/// not ordered after the write it sees, or a read of freed memory, is reported.
struct untracked_memory {
  static void allocated(const void*, std::size_t) noexcept {}
  static void freed(const void*, std::size_t) noexcept {}
  static void read(const void*, std::size_t) noexcept {}
  static void written(const void*, std::size_t) noexcept {}
};

/// The lock of the locked and single_thread policies' leaves: there is nothing to exclude, because
/// the whole tree is already exclusive to the inserting thread.
struct no_lock {
  static constexpr bool try_lock() noexcept { return true; }
  static constexpr void lock() noexcept {}
  static constexpr void unlock() noexcept {}
};

}  // namespace cknn::detail
