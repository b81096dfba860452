// SPDX-License-Identifier: BSD-3-Clause
// Allocation failure at every allocation of insert (a split, a rebuild of a too-deep subtree, an
// insert path beyond 64 links) and of erase: each time, the operation either completes or throws
// std::bad_alloc, and then the tree holds exactly the values it held before (the documented
// guarantee), passes verify(), and later inserts neither hang nor fail. This executable replaces
// the global operator new, so that the n-th allocation from now can be made to throw.
#include <atomic>
#include <cstdlib>
#include <new>
#include <thread>

#include "test_support.hpp"

namespace {
// -1: off. n >= 0: the allocation after n more allocations throws. Only the thread under test
// is armed (thread_local), so gtest's own allocations never fail.
thread_local long fail_after = -1;

void* allocate(std::size_t n, std::size_t align) {
  if (fail_after >= 0 && fail_after-- == 0) throw std::bad_alloc();
  void* p = nullptr;
  if (posix_memalign(&p, std::max(align, sizeof(void*)), n ? n : 1) != 0) throw std::bad_alloc();
  return p;
}
}  // namespace

void* operator new(std::size_t n) { return allocate(n, alignof(std::max_align_t)); }
void* operator new[](std::size_t n) { return allocate(n, alignof(std::max_align_t)); }
void* operator new(std::size_t n, std::align_val_t a) {
  return allocate(n, static_cast<std::size_t>(a));
}
void* operator new[](std::size_t n, std::align_val_t a) {
  return allocate(n, static_cast<std::size_t>(a));
}
// Every operator new above allocates with posix_memalign, so free() is the matching release. gcc
// (at -O1, once it inlines a delete into gtest's `new TestClass`) takes it for a mismatch with the
// standard operator new, which this file replaces.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { std::free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { std::free(p); }
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic pop
#endif

namespace {

template <class Policy>
class alloc_failure : public ::testing::Test {};
using policies = ::testing::Types<cknn::concurrent, cknn::locked, cknn::single_thread>;
TYPED_TEST_SUITE(alloc_failure, policies);

using key = Eigen::Vector3d;

template <class Tree>
std::vector<double> contents(const Tree& t) {
  std::vector<double> xs;
  t.for_each([&](const key& k) { xs.push_back(k.x() * 1e6 + k.y()); });
  std::sort(xs.begin(), xs.end());
  return xs;
}

/// Runs op on a fresh thread (so any per-thread state is created inside it too) with the
/// fail_at-th allocation failing; returns whether it threw bad_alloc, and in `reached` whether
/// that allocation happened at all.
template <class Op>
bool run_failing(long fail_at, bool& reached, Op op) {
  bool threw = false;
  std::thread t([&] {
    fail_after = fail_at;
    try {
      op();
    } catch (const std::bad_alloc&) {
      threw = true;
    }
    reached = fail_after < 0;
    fail_after = -1;
  });
  t.join();
  return threw;
}

TYPED_TEST(alloc_failure, every_failing_allocation_of_insert_and_erase_keeps_the_guarantee) {
  using tree_t = cknn::kd_tree<key, cknn::l2<3>, std::identity, TypeParam>;
  tree_t tree;
  std::size_t attempts = 0, failures = 0;
  // Keys sorted along x trigger splits and rebuilds of too-deep subtrees; then random keys.
  std::vector<key> keys;
  for (int i = 0; i < 400; ++i)
    keys.push_back(i < 250 ? key(i, 0.5, 0) : key(Eigen::Vector3d::Random() * 100));
  for (const key& k : keys) {
    for (long fail_at = 0;; ++fail_at) {
      const std::vector<double> before = contents(tree);
      bool reached = false;
      const bool threw = run_failing(fail_at, reached, [&] { tree.insert(k); });
      ++attempts;
      ASSERT_NO_THROW(cknn::verify(tree));
      if (threw) {
        ++failures;
        ASSERT_EQ(contents(tree), before) << "a failed insert changed the values";
        ASSERT_EQ(tree.size(), before.size());
        continue;  // and insert again, failing one allocation later
      }
      ASSERT_EQ(tree.size(), before.size() + 1);
      if (!reached) break;  // the insert made fewer than fail_at + 1 allocations: all covered
    }
  }
  // Every leaf but the first came from a split, each of which allocates: each was failed once.
  EXPECT_GE(failures, cknn::stats(tree).leaves - 1) << attempts << " attempts";
  // Erase allocates only in the survey that tightens the tree now and then, which absorbs a
  // failure (the tree keeps its shape); any failure that escapes must leave the tree as it was.
  for (std::size_t i = 0; i < keys.size(); i += 3) {
    for (long fail_at = 0;; ++fail_at) {
      const std::vector<double> before = contents(tree);
      bool reached = false, erased = false;
      const bool threw = run_failing(fail_at, reached, [&] { erased = tree.erase(keys[i]); });
      ASSERT_NO_THROW(cknn::verify(tree));
      if (threw) {
        ASSERT_EQ(contents(tree), before);
        continue;
      }
      ASSERT_TRUE(erased);
      break;  // erased; a failure it reached was absorbed, and the key is gone now
    }
  }
  // Nothing is left locked: more inserts complete.
  for (int i = 0; i < 2000; ++i) tree.insert(key(Eigen::Vector3d::Random()));
  EXPECT_NO_THROW(cknn::verify(tree));
}

}  // namespace
