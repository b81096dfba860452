#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// The test-only policy `cknn_model::relacy` under which the tree's own algorithms run inside the
// Relacy race detector: every cell, lock, reader counter and fence of the concurrent policy is a
// Relacy atomic or fence (relacy_atomics), and every access to plain node memory that the tree
// reports through its layout accessors is checked against Relacy's happens-before relation
// (shadow_memory). A read that is not ordered after the write it may see is a data race; a read
// of a node after it was freed is an access to freed memory. Include this after every standard
// and cknn header and after <relacy/relacy.hpp>; only one shadow_memory may exist at a time (one
// per Relacy iteration: the test suite owns it).
#include <cstddef>
#include <cstdint>
#include <iterator>
#include <map>

#include <cknn/policy.hpp>

namespace cknn_model {

inline rl::memory_order relacy_order(std::memory_order o) noexcept {
  switch (o) {
    case std::memory_order_relaxed:
      return rl::mo_relaxed;
    case std::memory_order_consume:
      return rl::mo_consume;
    case std::memory_order_acquire:
      return rl::mo_acquire;
    case std::memory_order_release:
      return rl::mo_release;
    case std::memory_order_acq_rel:
      return rl::mo_acq_rel;
    default:
      return rl::mo_seq_cst;
  }
}

/// std::atomic's interface, as the library calls it, over rl::atomic. Value-initialised like the
/// library's `std::atomic<T> v{}`.
template <class T>
class model_atomic {
 public:
  model_atomic() noexcept : v_(T{}) {}
  model_atomic(T v) noexcept : v_(v) {}  // NOLINT: as std::atomic's converting constructor
  model_atomic(const model_atomic&) = delete;
  model_atomic& operator=(const model_atomic&) = delete;

  T load(std::memory_order o) const noexcept { return v_.load(relacy_order(o)); }
  void store(T v, std::memory_order o) noexcept { v_.store(v, relacy_order(o)); }
  T exchange(T v, std::memory_order o) noexcept { return v_.exchange(v, relacy_order(o)); }
  bool compare_exchange_weak(T& expected, T desired, std::memory_order success,
                             std::memory_order failure) noexcept {
    return v_.compare_exchange_weak(expected, desired, relacy_order(success),
                                    relacy_order(failure));
  }
  T fetch_add(T d, std::memory_order o) noexcept { return v_.fetch_add(d, relacy_order(o)); }
  T fetch_sub(T d, std::memory_order o) noexcept { return v_.fetch_sub(d, relacy_order(o)); }

 private:
  mutable rl::atomic<T> v_;
};

/// The Atomics of detail/sync.hpp, made of Relacy's: a spin-wait yields to the scheduler, and
/// each simulated thread has its own reader slot.
struct relacy_atomics {
  template <class T>
  using atomic = model_atomic<T>;
  static void fence(std::memory_order o) noexcept { rl::atomic_thread_fence(relacy_order(o)); }
  static void relax() noexcept { rl::yield(1, $); }
  static std::size_t thread_slot() noexcept { return rl::thread_index(); }
};

/// Plain-memory tracking for the tree's reports. Allocation counts as a write of the whole block
/// by the allocating thread; each reported range then has its own Relacy variable, so that a read
/// is checked against the last write of exactly that range (or, before any, the allocation).
class shadow_memory {
 public:
  shadow_memory() noexcept { current_ = this; }
  shadow_memory(const shadow_memory&) = delete;
  shadow_memory& operator=(const shadow_memory&) = delete;
  ~shadow_memory() {
    for (auto& [at, b] : blocks_) release(b);
    current_ = nullptr;
  }

  static void allocated(const void* p, std::size_t bytes) noexcept {
    shadow_memory& s = *current_;
    const auto at = address(p);
    if (auto old = s.blocks_.find(at); old != s.blocks_.end()) {  // reused after a free
      s.release(old->second);
      s.blocks_.erase(old);
    }
    block& b = s.blocks_[at];
    b.bytes = bytes;
    b.whole = rl::ctx().var_ctor();
    b.whole->init(*rl::ctx().threadx_);
  }
  static void freed(const void* p, std::size_t bytes) noexcept {
    block* b = current_->find(p);
    RL_ASSERT_IMPL(b && !b->freed && b->bytes == bytes, rl::test_result_double_free,
                   "cknn model: freeing memory that is not a live node", $);
    // A free is a write of the whole block: it must follow every earlier access.
    check(b->whole->store(*rl::ctx().threadx_), "cknn model: free races with an access");
    for (auto& [at, v] : b->ranges) check(v->store(*rl::ctx().threadx_), "cknn model: free races");
    b->freed = true;
  }
  static void read(const void* p, std::size_t bytes) noexcept { access(p, bytes, false); }
  static void written(const void* p, std::size_t bytes) noexcept { access(p, bytes, true); }

 private:
  struct block {
    std::size_t bytes = 0;
    bool freed = false;
    rl::var_data* whole = nullptr;                   // the allocation's write
    std::map<std::uintptr_t, rl::var_data*> ranges;  // by first byte: the reported ranges
  };

  static std::uintptr_t address(const void* p) noexcept {
    return reinterpret_cast<std::uintptr_t>(p);
  }
  static void check(bool ordered, const char* what) noexcept {
    RL_ASSERT_IMPL(ordered, rl::test_result_data_race, what, $);
  }
  static void access(const void* p, std::size_t bytes, bool write) noexcept {
    block* b = current_->find(p);
    if (!b) return;  // not node memory (a caller's buffer)
    RL_ASSERT_IMPL(!b->freed, rl::test_result_access_to_freed_memory,
                   "cknn model: access to a freed node", $);
    RL_ASSERT_IMPL(address(p) + bytes <= current_->end_of(p), rl::test_result_user_assert_failed,
                   "cknn model: an access runs past the end of its node", $);
    auto& th = *rl::ctx().threadx_;
    auto [it, fresh] = b->ranges.try_emplace(address(p), nullptr);
    if (fresh) {
      // A range's first access is checked against the allocation, then tracked on its own.
      check(write ? b->whole->store(th) : b->whole->load(th),
            "cknn model: first access to a range races with its node's allocation");
      it->second = rl::ctx().var_ctor();
      it->second->init(th);
      if (!write) return;
    }
    check(write ? it->second->store(th) : it->second->load(th),
          write ? "cknn model: plain write races" : "cknn model: plain read races with a write");
  }
  block* find(const void* p) noexcept {
    auto it = blocks_.upper_bound(address(p));
    if (it == blocks_.begin()) return nullptr;
    --it;
    return address(p) < it->first + it->second.bytes ? &it->second : nullptr;
  }
  std::uintptr_t end_of(const void* p) noexcept {
    auto it = std::prev(blocks_.upper_bound(address(p)));
    return it->first + it->second.bytes;
  }
  void release(block& b) noexcept {
    for (auto& [at, v] : b.ranges) rl::ctx().var_dtor(v);
    b.ranges.clear();
    rl::ctx().var_dtor(b.whole);
  }

  std::map<std::uintptr_t, block> blocks_;
  static inline shadow_memory* current_ = nullptr;
};

/// The model policy: the concurrent policy's algorithm over Relacy's atomics and shadow memory.
struct relacy {};

}  // namespace cknn_model

template <>
struct cknn::detail::policy_traits<cknn_model::relacy> {
  static constexpr bool atomic = true;
  static constexpr bool concurrent_readers = true;
  using atomics = cknn_model::relacy_atomics;
  using lock_atomics = cknn_model::relacy_atomics;
  template <class T>
  using cell_type = cell<T, atomics>;
  using leaf_lock = spin_lock<atomics>;
  using structure_lock = no_structure_lock;
  using plain_memory = cknn_model::shadow_memory;
};
