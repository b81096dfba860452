#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/reclaim.hpp -- safe reclamation of replaced nodes while readers stay wait-free.
//
// A split replaces a leaf that concurrent readers (queries, and inserts waiting on its lock) may
// still be inside, so the leaf cannot be freed at once. `reclaimer` frees it once every operation
// that could have reached it has finished, with a two-phase reader count (the idea of classic
// user-space RCU, made non-blocking for the reclaiming side):
//   - A reader enters by reading the phase, incrementing its slot's counter for that phase and
//     issuing a seq_cst fence; it leaves by decrementing the same counter. Three atomic operations
//     and a fence, no loop: readers stay wait-free. Threads spread over `slot_count` cache-line
//     slots, so readers on different cores do not share counters.
//   - Retired nodes collect in `current_`. A reclaim attempt (a try-lock, never a wait) fences,
//     and if no reader is still counted in the phase *before* the current one, frees `previous_`,
//     moves `current_` to `previous_`, and flips the phase. A node is thus freed at the second
//     successful attempt after its retirement. docs/concurrency.md gives the proof.
// Attempts are made every `batch` retirements, so their cost (reading every slot) is amortised
// and at most about 2 * batch nodes wait for reclamation at any time. Retired objects are chained
// through a `retired_link` they embed, so retiring never allocates and never fails.
//
// Thread contract: enter/leave/retire from any thread; `drain` only when no operation runs.
// `Atomics` (detail/sync.hpp) supplies the atomics and fences: std_atomics in the library.
//
//   struct node : retired_link { ... };
//   reclaimer<> r{[](retired_link* p, const void*) { delete static_cast<node*>(p); }, nullptr};
//   { reclaimer<>::guard g(r); /* read nodes */ }
//   r.retire(old);                      // after old was unlinked
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <mutex>

#include "sync.hpp"

namespace cknn::detail {

/// The part of a retired object the reclaimer uses: the next object in its list of retired
/// objects. Written only by the reclaimer, under its lock, once the object is unlinked; readers
/// never read it (they read the object's other members, which stay unchanged until it is freed).
struct retired_link {
  retired_link* next_retired = nullptr;  // guarded by reclaimer::retired_lock_
};

template <class Atomics = std_atomics>
class reclaimer {
  using counter = typename Atomics::template atomic<std::uint32_t>;

 public:
  static constexpr std::size_t slot_count = 64;
  static constexpr std::size_t batch = 64;
  using free_function = void (*)(retired_link*, const void*);

  /// free_fn(p, context) frees a retired object p. Default-constructed, a reclaimer only
  /// counts readers (retire must not be called).
  reclaimer() = default;
  reclaimer(free_function free_fn, const void* context) noexcept
      : free_fn_(free_fn), context_(context) {}
  reclaimer(const reclaimer&) = delete;
  reclaimer& operator=(const reclaimer&) = delete;

  /// An operation's membership in the current phase; leaving happens in the destructor.
  class guard {
   public:
    explicit guard(reclaimer& r) noexcept : counter_(r.enter()) {}
    guard(const guard&) = delete;
    guard& operator=(const guard&) = delete;
    ~guard() {
      // [reader.leave] release: every read of nodes above happens before a reclaimer that sees
      // this decrement frees them; pairs with the acquire loads in [reclaim.check].
      counter_->fetch_sub(1, std::memory_order_release);
    }

   private:
    counter* counter_;
  };

  /// Queues p for freeing once no reader can hold it; may free older retired objects now.
  /// Called after p was unlinked (its replacement published). Never allocates, never throws.
  void retire(retired_link* p) noexcept {
    // [retire.fence] seq_cst: the unlink of p is sequenced before this fence, so a reader whose
    // [reader.fence] follows it in the total order cannot reach p, and one whose fence precedes it
    // is counted where every later [reclaim.check] sees it (docs/concurrency.md).
    Atomics::fence(std::memory_order_seq_cst);
    retired_link* to_free = nullptr;
    {
      std::lock_guard lock(retired_lock_);
      p->next_retired = current_, current_ = p;
      ++current_count_;
      if (++since_attempt_ < batch) return;
      since_attempt_ = 0;
      to_free = try_advance();
    }
    free_list(to_free);  // outside the lock
  }

  /// Makes two reclaim attempts now, so that a burst of retirements (a rebuild retires a whole
  /// subtree at once) is freed without waiting for 2 * batch later ones. Call outside a guard:
  /// the caller's own membership would hold back the second attempt. Never waits, never throws.
  void collect() noexcept {
    for (int attempt = 0; attempt < 2; ++attempt) {
      retired_link* to_free = nullptr;
      {
        std::lock_guard lock(retired_lock_);
        since_attempt_ = 0;
        to_free = try_advance();
      }
      free_list(to_free);  // outside the lock
    }
  }

  /// Frees everything retired. Only when no operation runs (destruction, clear).
  void drain() noexcept {
    free_list(previous_);
    free_list(current_);
    previous_ = current_ = nullptr;
    previous_count_ = current_count_ = 0;
  }

  /// Retired objects not yet freed.
  std::size_t pending() const {
    std::lock_guard lock(retired_lock_);
    return previous_count_ + current_count_;
  }

 private:
  struct alignas(cache_line) slot {
    std::array<counter, 2> readers{};  // readers inside, per phase
  };

  counter* enter() noexcept {
    // [phase.read] acquire: pairs with [phase.flip]; a reader that sees the new phase also sees
    // every unlink made before the flip, so it cannot reach the nodes retired before it.
    const std::uint32_t phase = phase_.load(std::memory_order_acquire);
    counter* c = &slots_[Atomics::thread_slot() % slot_count].readers[phase & 1];
    // relaxed: ordered before this reader's node loads by the fence below.
    c->fetch_add(1, std::memory_order_relaxed);
    // [reader.fence] seq_cst: either this fence precedes a reclaimer's [reclaim.fence] in the
    // single total order -- then that reclaimer's counter loads see the increment above -- or it
    // follows it, and then every node load below sees the unlinks made before that fence.
    Atomics::fence(std::memory_order_seq_cst);
    return c;
  }

  /// Under retired_lock_. If the phase before the current one has drained, returns `previous_`
  /// (to be freed), ages `current_` and flips the phase; else returns null.
  retired_link* try_advance() noexcept {
    // [reclaim.fence] seq_cst: see [reader.fence]; every node in current_ was unlinked before.
    Atomics::fence(std::memory_order_seq_cst);
    const std::uint32_t phase = phase_.load(std::memory_order_relaxed);  // only flipped here
    for (const slot& s : slots_)
      // [reclaim.check] acquire: pairs with [reader.leave]; a zero means those readers are done.
      if (s.readers[(phase + 1) & 1].load(std::memory_order_acquire) != 0) return nullptr;
    retired_link* to_free = previous_;
    previous_ = current_, previous_count_ = current_count_;
    current_ = nullptr, current_count_ = 0;
    // [phase.flip] release: pairs with [phase.read].
    phase_.store(phase + 1, std::memory_order_release);
    return to_free;
  }

  void free_list(retired_link* p) const noexcept {
    while (p) {
      retired_link* next = p->next_retired;
      free_fn_(p, context_);
      p = next;
    }
  }

  std::array<slot, slot_count> slots_{};
  alignas(cache_line) counter phase_{0};  // [phase.read]/[phase.flip]
  free_function free_fn_ = nullptr;
  const void* context_ = nullptr;
  mutable spin_lock<Atomics> retired_lock_;
  std::size_t since_attempt_ = 0;     // guarded by retired_lock_
  retired_link* current_ = nullptr;   // guarded by retired_lock_: retired since the last flip
  retired_link* previous_ = nullptr;  // guarded by retired_lock_: retired before the last flip
  std::size_t current_count_ = 0, previous_count_ = 0;  // guarded by retired_lock_
};

/// The reclaimer of the locked and single_thread policies: replaced nodes are freed at once, so
/// there is nothing to track.
struct no_reclaimer {
  no_reclaimer(reclaimer<>::free_function, const void*) noexcept {}
  struct guard {
    explicit guard(no_reclaimer&) noexcept {}
  };
  static constexpr void drain() noexcept {}
  static constexpr void collect() noexcept {}
  static constexpr std::size_t pending() noexcept { return 0; }
};

}  // namespace cknn::detail
