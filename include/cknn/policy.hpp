#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/policy.hpp -- the three concurrency policies of kd_tree and linear.
//
// A policy chooses how the one algorithm synchronises; it never changes what a query returns.
//   concurrent     any number of threads insert and query at once; queries are wait-free (no lock,
//                  no retry loop), an insert waits while another writer or a rebuild holds its leaf
//                  (kd_tree.hpp's thread contract lists every wait).
//   locked         one std::shared_mutex per structure: insert takes it exclusively, queries take
//   it
//                  shared; inside, plain memory (no atomics). The paper's "locked" comparison
//                  point.
//   single_thread  no synchronisation at all; one thread at a time, or the caller's own lock.
//
//   cknn::kd_tree<Key, cknn::l2<3>, std::identity, cknn::locked> tree;
//   tree.insert(k);            // exclusive lock
//   auto n = tree.nearest(k);  // shared lock
#include <mutex>
#include <shared_mutex>
#include <type_traits>

#include "detail/sync.hpp"

namespace cknn {

/// Wait-free queries beside concurrent inserts; per-leaf spin locks for inserts.
struct concurrent {};
/// A reader/writer lock around a tree that uses no atomics inside.
struct locked {};
/// No synchronisation.
struct single_thread {};

namespace detail {

/// Lock used for a whole structure: none for concurrent and single_thread.
struct no_structure_lock {
  void lock() noexcept {}
  void unlock() noexcept {}
  void lock_shared() noexcept {}
  void unlock_shared() noexcept {}
};

/// What a policy is made of. Only the three policies above are part of the library; a test may
/// specialise this for a policy of its own (a model checker's atomics and plain-memory tracking).
template <class Policy>
struct policy_traits {
  static_assert(std::is_same_v<Policy, concurrent> || std::is_same_v<Policy, locked> ||
                    std::is_same_v<Policy, single_thread>,
                "cknn: the policy must be cknn::concurrent, cknn::locked or cknn::single_thread");
  /// Whether cells are atomic (only the concurrent policy needs them).
  static constexpr bool atomic = std::is_same_v<Policy, concurrent>;
  /// Whether readers may be inside a node while an insert replaces it (only concurrent), so that
  /// replaced nodes must be retired instead of freed.
  static constexpr bool concurrent_readers = atomic;
  /// Where cells' atomics come from (detail/sync.hpp).
  using atomics = std::conditional_t<atomic, std_atomics, no_atomics>;
  /// The atomics of locks that every policy keeps (a tree's rebuild lock).
  using lock_atomics = std_atomics;
  template <class T>
  using cell_type = cell<T, atomics>;
  using leaf_lock = std::conditional_t<atomic, spin_lock<atomics>, no_lock>;
  using structure_lock =
      std::conditional_t<std::is_same_v<Policy, locked>, std::shared_mutex, no_structure_lock>;
  /// Told of every access to plain node memory that other threads may reach (detail/sync.hpp).
  using plain_memory = untracked_memory;
};

}  // namespace detail
}  // namespace cknn
