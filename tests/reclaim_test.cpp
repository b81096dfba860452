// SPDX-License-Identifier: BSD-3-Clause
// cknn::detail::reclaimer on its own: nothing retired is freed while a reader that entered
// before its retirement is still pinned (reclaimer::guard), everything is freed exactly once by
// collect() once readers have left and by drain(), and pending() stays within 2 * batch plus what
// pinned readers hold back. Deterministic single-threaded cases trace the two-phase protocol step
// by step; a multi-threaded stress (readers, writers retiring what they unlinked, collectors,
// oversubscribed) checks that no reader ever sees a freed object: the free callback poisons a
// plain (non-atomic) payload that readers read, so a premature free is both a failed check here
// and a data race under ThreadSanitizer. CKNN_STRESS_SCALE (default 1) scales the stress.
#include <gtest/gtest.h>
#include <cknn/detail/reclaim.hpp>

#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <latch>
#include <memory>
#include <string>
#include <thread>
#include <vector>

namespace {

using reclaimer = cknn::detail::reclaimer<>;
using cknn::detail::retired_link;

double env_or(const char* name, double fallback) {
  const char* v = std::getenv(name);
  return v ? std::atof(v) : fallback;
}

constexpr std::uint64_t poison = 0xdeadbeefdeadbeefULL;

/// A retired object: `payload` is plain memory that readers read and the free callback poisons;
/// `frees` counts how often it was freed (exactly once is right).
struct object : retired_link {
  std::uint64_t payload = 0;
  std::atomic<int> frees{0};
};

/// The free callback: poisons and counts. Objects stay allocated (owned by the test), so a
/// premature free is observable instead of undefined.
void free_object(retired_link* p, const void* context) {
  auto* o = static_cast<object*>(p);
  o->payload = poison;
  o->frees.fetch_add(1, std::memory_order_relaxed);
  static_cast<std::atomic<std::size_t>*>(const_cast<void*>(context))
      ->fetch_add(1, std::memory_order_relaxed);
}

struct fixture {
  std::atomic<std::size_t> freed{0};
  reclaimer r{free_object, &freed};
  std::vector<std::unique_ptr<object>> objects;
  object* make() {
    objects.push_back(std::make_unique<object>());
    objects.back()->payload = objects.size();
    return objects.back().get();
  }
  void retire_new(std::size_t n) {
    for (std::size_t i = 0; i < n; ++i) r.retire(make());
  }
  std::size_t freed_objects() const {
    std::size_t n = 0;
    for (const auto& o : objects) {
      EXPECT_LE(o->frees.load(), 1) << "an object was freed twice";
      n += o->frees.load() == 1;
    }
    return n;
  }
};

TEST(reclaim, unpinned_retirement_is_freed_by_collect) {
  fixture f;
  object* x = f.make();
  f.r.retire(x);
  EXPECT_EQ(f.r.pending(), 1u);
  EXPECT_EQ(x->frees.load(), 0) << "freed at retirement, before any reclaim attempt";
  f.r.collect();  // the first attempt ages x, the second frees it
  EXPECT_EQ(x->frees.load(), 1);
  EXPECT_EQ(x->payload, poison);
  EXPECT_EQ(f.r.pending(), 0u);
  EXPECT_EQ(f.freed.load(), 1u) << "the free callback gets the context";
}

TEST(reclaim, reader_pinned_before_retirement_holds_it) {
  fixture f;
  object* x = f.make();
  {
    reclaimer::guard g(f.r);
    f.r.retire(x);
    for (int i = 0; i < 4; ++i) {
      f.r.collect();
      EXPECT_EQ(x->frees.load(), 0) << "freed while a reader that could hold it is pinned";
    }
    f.retire_new(5 * reclaimer::batch);  // attempts triggered by retirements, too
    EXPECT_EQ(x->frees.load(), 0);
    EXPECT_EQ(f.freed_objects(), 0u);
    EXPECT_EQ(f.r.pending(), 5 * reclaimer::batch + 1) << "held back by the pinned reader";
  }
  f.r.collect();
  EXPECT_EQ(f.freed_objects(), f.objects.size()) << "a drained reader still holds objects back";
  EXPECT_EQ(f.r.pending(), 0u);
}

// Reader a pins phase 0, x is retired and aged (phase flips to 1), reader b pins phase 1, y is
// retired. Once a leaves, x is freed although b is still pinned (b entered after x was
// unlinked), but y is not (b may hold it) until b leaves.
TEST(reclaim, phases_free_what_no_pinned_reader_can_hold) {
  fixture f;
  object* x = f.make();
  object* y = f.make();
  auto a = std::make_unique<reclaimer::guard>(f.r);
  f.r.retire(x);
  f.r.collect();
  EXPECT_EQ(x->frees.load(), 0);
  auto b = std::make_unique<reclaimer::guard>(f.r);
  f.r.retire(y);
  f.r.collect();
  EXPECT_EQ(x->frees.load(), 0) << "freed while reader a is pinned";
  a.reset();
  f.r.collect();
  EXPECT_EQ(x->frees.load(), 1) << "x held back by a reader that entered after its retirement";
  EXPECT_EQ(y->frees.load(), 0) << "y freed while reader b, pinned before its retirement, is";
  f.r.collect();
  EXPECT_EQ(y->frees.load(), 0);
  b.reset();
  f.r.collect();
  EXPECT_EQ(y->frees.load(), 1);
  EXPECT_EQ(f.r.pending(), 0u);
}

// Without readers, an attempt every `batch` retirements frees the batch before the last one:
// pending() runs batch - 1, then 2 * batch at most, never more.
TEST(reclaim, pending_is_bounded_by_two_batches) {
  fixture f;
  constexpr std::size_t b = reclaimer::batch;
  f.retire_new(b - 1);
  EXPECT_EQ(f.r.pending(), b - 1);
  EXPECT_EQ(f.freed.load(), 0u);
  f.retire_new(1);  // the first attempt: ages the first batch, frees nothing
  EXPECT_EQ(f.r.pending(), b);
  EXPECT_EQ(f.freed.load(), 0u);
  std::size_t peak = 0;
  for (std::size_t i = 0; i < 20 * b; ++i) {
    f.r.retire(f.make());
    peak = std::max(peak, f.r.pending());
    EXPECT_EQ(f.r.pending() + f.freed.load(), f.objects.size());
  }
  EXPECT_LE(peak, 2 * b);
  EXPECT_EQ(f.r.pending(), b) << "right after an attempt, one batch waits";
  EXPECT_EQ(f.freed_objects(), f.objects.size() - b);
  // Every retirement before the last two attempts' batches is freed, the others not.
  for (std::size_t i = 0; i < f.objects.size(); ++i)
    EXPECT_EQ(f.objects[i]->frees.load(), i + b < f.objects.size() ? 1 : 0) << "object " << i;
}

// A reader pinned for long holds back everything retired meanwhile; within two batches of
// retirements after it leaves, pending() is back within 2 * batch.
TEST(reclaim, backlog_of_a_long_reader_is_freed_after_it_leaves) {
  fixture f;
  constexpr std::size_t b = reclaimer::batch;
  {
    reclaimer::guard g(f.r);
    f.retire_new(10 * b);
    EXPECT_EQ(f.r.pending(), 10 * b);
  }
  f.retire_new(2 * b);
  EXPECT_LE(f.r.pending(), 2 * b);
  EXPECT_GE(f.freed.load(), 10 * b);
}

TEST(reclaim, drain_frees_everything_once) {
  fixture f;
  {
    reclaimer::guard g(f.r);
    f.retire_new(3 * reclaimer::batch + 7);
  }
  f.r.drain();
  EXPECT_EQ(f.r.pending(), 0u);
  EXPECT_EQ(f.freed_objects(), f.objects.size());
  f.r.collect();  // nothing left to free twice
  f.r.drain();
  EXPECT_EQ(f.freed.load(), f.objects.size());
}

TEST(reclaim, guards_nest_and_count_per_phase) {
  fixture f;
  object* x = f.make();
  auto outer = std::make_unique<reclaimer::guard>(f.r);
  auto inner = std::make_unique<reclaimer::guard>(f.r);
  f.r.retire(x);
  inner.reset();
  f.r.collect();
  EXPECT_EQ(x->frees.load(), 0) << "one of two readers left; the other still holds x";
  outer.reset();
  f.r.collect();
  EXPECT_EQ(x->frees.load(), 1);
}

// Writers publish a fresh object in a shared cell and retire the one they replaced; readers pin,
// load the cell, read its payload a few times and check it was never freed; one thread calls
// collect() between its own guards. 8 threads, whatever the core count.
TEST(reclaim, stress_no_reader_sees_a_freed_object) {
  const double scale = env_or("CKNN_STRESS_SCALE", 1);
  const auto per_writer = static_cast<std::size_t>(300000 * scale) + 2000;
  constexpr int writers = 3, readers = 4;
  std::atomic<std::size_t> freed{0};
  reclaimer r{free_object, &freed};
  std::vector<std::unique_ptr<object>> pool(writers * per_writer + 1);
  for (std::size_t i = 0; i < pool.size(); ++i) {
    pool[i] = std::make_unique<object>();
    pool[i]->payload = i + 1;
  }
  std::atomic<object*> cell{pool.back().get()};
  std::atomic<int> writers_left{writers};
  std::atomic<std::size_t> violations{0}, reads{0};
  std::atomic<std::size_t> max_pending{0};
  std::latch start(writers + readers + 1);
  std::vector<std::thread> threads;
  for (int w = 0; w < writers; ++w)
    threads.emplace_back([&, w] {
      start.arrive_and_wait();
      for (std::size_t i = 0; i < per_writer; ++i) {
        object* fresh = pool[std::size_t(w) * per_writer + i].get();
        // acq_rel: the fresh payload is published to readers; the old one is unlinked here.
        object* old = cell.exchange(fresh, std::memory_order_acq_rel);
        r.retire(old);
        if (i % 16 == 0) std::this_thread::yield();  // let the readers in, on few cores
        if (i % 256 == 0) {
          std::size_t p = r.pending(), m = max_pending.load();
          while (p > m && !max_pending.compare_exchange_weak(m, p)) {
          }
        }
      }
      writers_left.fetch_sub(1);
    });
  for (int t = 0; t < readers; ++t)
    threads.emplace_back([&] {
      std::size_t n = 0;
      start.arrive_and_wait();
      do {
        reclaimer::guard g(r);
        const object* o = cell.load(std::memory_order_acquire);
        for (int k = 0; k < 3; ++k) {
          const std::uint64_t v = o->payload;  // plain: a race with a premature free
          if (v == poison || v == 0 || o->frees.load(std::memory_order_relaxed) != 0)
            violations.fetch_add(1);
          if (k == 1 && n % 8 == 0) std::this_thread::yield();  // pinned, descheduled
        }
        ++n;
      } while (writers_left.load(std::memory_order_relaxed) > 0);
      reads.fetch_add(n);
    });
  threads.emplace_back([&] {
    start.arrive_and_wait();
    while (writers_left.load(std::memory_order_relaxed) > 0) {
      r.collect();
      std::this_thread::yield();
    }
  });
  for (auto& t : threads) t.join();
  EXPECT_EQ(violations.load(), 0u) << "readers saw freed objects";
  EXPECT_GT(reads.load(), 0u);
  const std::size_t retired = writers * per_writer;
  EXPECT_EQ(freed.load() + r.pending(), retired) << "retired objects lost";
  r.collect();  // quiescent: everything retired is freed
  EXPECT_EQ(r.pending(), 0u);
  EXPECT_EQ(freed.load(), retired);
  std::size_t once = 0;
  for (const auto& o : pool) once += o->frees.load() == 1;
  EXPECT_EQ(once, retired) << "some object freed twice or never";
  EXPECT_EQ(pool.back()->frees.load(), 1) << "the first published object";
  std::printf("reads %zu, peak pending %zu (2 * batch = %zu)\n", reads.load(), max_pending.load(),
              2 * reclaimer::batch);
}

}  // namespace
