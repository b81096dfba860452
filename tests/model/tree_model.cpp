// SPDX-License-Identifier: BSD-3-Clause
// The kd-tree's own insert, split, erase, compaction, rebuild, bulk publish and reclamation code,
// run under the Relacy race detector (tests/model/relacy_policy.hpp) in small scenarios of two or
// three threads with leaves of 2-4 values. Relacy explores schedules and the C++ memory model's
// weak behaviours (a relaxed load may return an older store); each scenario asserts the paper's
// properties, and Relacy reports data races on node memory, reads of freed nodes, leaks and
// failed assertions with the execution history.
//
// Properties asserted in every scenario:
//   found      a value whose insert completed before a query began (the query synchronised with
//              it through a release/acquire flag) is found, at distance 0;
//   stays      a value a query found is found by that thread's later queries until it is erased;
//   exact      no query returns a value twice, a value that was never inserted, or one whose
//              erase completed before it began; every distance is exact;
//   final      after the threads joined, the tree holds exactly the expected multiset and
//              cknn::verify passes.
//
// Usage: cknn_model [iterations] [scenario] [bound]   (default: 20000 random schedules of every
// scenario; "bound": every schedule with at most 2 preemptions instead, up to the iterations).
// Exits 1 if any scenario fails.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include <cknn/inspect.hpp>
#include <cknn/kd_tree.hpp>
#include <cknn/lp.hpp>

// Relacy after every standard and cknn header: it defines macros (malloc, free, assert) that must
// not reach them.
#include <relacy/relacy.hpp>

#include "relacy_policy.hpp"

namespace {

using key = Eigen::Vector2d;

template <std::size_t LeafSize>
using model_tree = cknn::kd_tree<key, cknn::l2<2>, std::identity, cknn_model::relacy, LeafSize>;

key at(double x, double y = 0) { return key{x, y}; }

/// The values `within` finds around (0, 0) in a radius that holds every key the scenarios use.
template <class Tree>
std::vector<key> everything(const Tree& t) {
  std::vector<cknn::neighbor<key, double>> out;
  t.within(at(0), 1e3, out);
  std::vector<key> values;
  for (const auto& n : out) {
    RL_ASSERT(std::abs(n.distance - n.value.norm()) <= 1e-12);  // exact
    values.push_back(n.value);
  }
  return values;
}

bool same_key(const key& a, const key& b) { return a.x() == b.x() && a.y() == b.y(); }
std::size_t count(const std::vector<key>& v, const key& k) {
  return static_cast<std::size_t>(
      std::count_if(v.begin(), v.end(), [&](const key& x) { return same_key(x, k); }));
}

/// Whether a query of radius 0.5 around k finds k: it prunes by the regions of the links above
/// k's leaf, so it misses k when one of them does not contain it.
template <class Tree>
bool found_nearby(const Tree& t, const key& k) {
  std::vector<cknn::neighbor<key, double>> out;
  t.within(k, 0.5, out);
  return std::any_of(out.begin(), out.end(), [&](const auto& n) { return same_key(n.value, k); });
}

/// The values for_each visits.
template <class Tree>
std::vector<key> visited(const Tree& t) {
  std::vector<key> v;
  t.for_each([&](const key& k) { v.push_back(k); });
  return v;
}

/// exact: each value at most once and only from `allowed`.
void assert_exact(const std::vector<key>& found, const std::vector<key>& allowed) {
  for (const key& k : found) {
    RL_ASSERT(count(found, k) == 1);
    RL_ASSERT(count(allowed, k) == 1);
  }
}

/// found: a completed insert of k is seen by nearest and by within.
template <class Tree>
void assert_found(const Tree& t, const key& k) {
  const auto n = t.nearest(k);
  RL_ASSERT(n && n->distance == 0 && same_key(n->value, k));
  RL_ASSERT(count(everything(t), k) == 1);
}

/// final: the tree holds exactly `expected` and is well formed.
template <class Tree>
void assert_final(const Tree& t, const std::vector<key>& expected) {
  const std::vector<key> all = everything(t);
  RL_ASSERT(all.size() == expected.size());
  for (const key& k : expected) RL_ASSERT(count(all, k) == count(expected, k));
  RL_ASSERT(t.size() == expected.size());
  std::size_t visited = 0;
  t.for_each([&](const key&) { ++visited; });
  RL_ASSERT(visited == expected.size());
  bool ok = true;
  try {
    cknn::verify(t);
  } catch (const std::exception&) {
    ok = false;
  }
  RL_ASSERT(ok);
}

// Each scenario owns its shadow memory before its tree, so the tree is destroyed first. Relacy
// constructs a fresh suite for every iteration.

/// An insert racing queries through a leaf append (leaf of 4, no split).
struct append_vs_query : rl::test_suite<append_vs_query, 2> {
  cknn_model::shadow_memory shadow;
  model_tree<4> tree;
  rl::atomic<int> inserted{0};
  void before() { tree.insert(at(1)); }
  void thread(unsigned i) {
    if (i == 0) {
      tree.insert(at(2));
      inserted.store(1, rl::mo_release);
      tree.insert(at(3));
    } else {
      const bool synced = inserted.load(rl::mo_acquire) == 1;
      const std::vector<key> first = everything(tree);
      assert_exact(first, {at(1), at(2), at(3)});
      RL_ASSERT(count(first, at(1)) == 1);              // found (inserted before the threads)
      if (synced) RL_ASSERT(count(first, at(2)) == 1);  // found
      const std::vector<key> second = everything(tree);
      for (const key& k : first) RL_ASSERT(count(second, k) == 1);  // stays
      // stays, through the regions: a value found is inside every region above it
      for (const key& k : first) RL_ASSERT(found_nearby(tree, k));
    }
  }
  void after() { assert_final(tree, {at(1), at(2), at(3)}); }
};

/// An insert whose split replaces and retires a full leaf (leaf of 2) racing a query.
struct split_vs_query : rl::test_suite<split_vs_query, 2> {
  cknn_model::shadow_memory shadow;
  model_tree<2> tree;
  rl::atomic<int> inserted{0};
  void before() {
    tree.insert(at(1));
    tree.insert(at(2));
  }
  void thread(unsigned i) {
    if (i == 0) {
      tree.insert(at(3));  // splits the full root leaf
      inserted.store(1, rl::mo_release);
    } else {
      const auto n = tree.nearest(at(3));
      RL_ASSERT(n && (same_key(n->value, at(3)) || same_key(n->value, at(2))));
      const bool synced = inserted.load(rl::mo_acquire) == 1;
      const std::vector<key> all = everything(tree);
      assert_exact(all, {at(1), at(2), at(3)});
      RL_ASSERT(count(all, at(1)) == 1 && count(all, at(2)) == 1);  // found, across the split
      if (synced) assert_found(tree, at(3));
      if (same_key(n->value, at(3))) assert_found(tree, at(3));  // stays
      const std::vector<key> walked = visited(tree);             // for_each beside the split
      assert_exact(walked, {at(1), at(2), at(3)});
      RL_ASSERT(count(walked, at(1)) == 1 && count(walked, at(2)) == 1);
    }
  }
  void after() { assert_final(tree, {at(1), at(2), at(3)}); }
};

/// for_each while inserts split a leaf below the root branch (an inner link is replaced).
struct for_each_vs_inner_split : rl::test_suite<for_each_vs_inner_split, 2> {
  cknn_model::shadow_memory shadow;
  model_tree<2> tree;
  void before() {
    for (int x = 1; x <= 3; ++x) tree.insert(at(x));  // a root branch over two leaves
  }
  void thread(unsigned i) {
    if (i == 0) {
      tree.insert(at(4));
      tree.insert(at(5));  // the right leaf is full: splits below the root
    } else {
      for (int round = 0; round < 2; ++round) {
        const std::vector<key> walked = visited(tree);
        assert_exact(walked, {at(1), at(2), at(3), at(4), at(5)});
        for (int x = 1; x <= 3; ++x) RL_ASSERT(count(walked, at(x)) == 1);
      }
    }
  }
  void after() { assert_final(tree, {at(1), at(2), at(3), at(4), at(5)}); }
};

/// Two inserts that both reach, and may both try to split, the same full leaf.
struct two_splits : rl::test_suite<two_splits, 2> {
  cknn_model::shadow_memory shadow;
  model_tree<2> tree;
  void before() {
    tree.insert(at(1));
    tree.insert(at(2));
  }
  void thread(unsigned i) {
    const key mine = i == 0 ? at(3) : at(0, 1);
    tree.insert(mine);
    assert_found(tree, mine);  // found by the inserting thread itself
    assert_exact(everything(tree), {at(1), at(2), at(3), at(0, 1)});
  }
  void after() { assert_final(tree, {at(1), at(2), at(3), at(0, 1)}); }
};

/// Erases that compact a leaf (replace it by a copy of its live values) racing a query.
struct erase_compact_vs_query : rl::test_suite<erase_compact_vs_query, 2> {
  cknn_model::shadow_memory shadow;
  model_tree<4> tree;
  rl::atomic<int> erased{0};
  void before() {
    for (int x = 1; x <= 4; ++x) tree.insert(at(x));
  }
  void thread(unsigned i) {
    if (i == 0) {
      RL_ASSERT(tree.erase(at(1)));
      erased.store(1, rl::mo_release);
      RL_ASSERT(tree.erase(at(2)));  // a quarter of the live count dead: compacts
    } else {
      const bool synced = erased.load(rl::mo_acquire) == 1;
      const std::vector<key> all = everything(tree);
      assert_exact(all, {at(1), at(2), at(3), at(4)});
      RL_ASSERT(count(all, at(3)) == 1 && count(all, at(4)) == 1);  // never erased: found
      if (synced) RL_ASSERT(count(all, at(1)) == 0);                // its erase completed before
      assert_found(tree, at(4));                                    // stays
    }
  }
  void after() { assert_final(tree, {at(3), at(4)}); }
};

/// Erases of duplicate keys that lie on a split plane (so on either side of it) racing an insert
/// of one more copy and a query.
struct erase_ties_vs_insert : rl::test_suite<erase_ties_vs_insert, 3> {
  cknn_model::shadow_memory shadow;
  model_tree<2> tree;
  void before() {
    for (double x : {1.0, 2.0, 3.0, 2.0, 2.0}) tree.insert(at(x));  // the first split is at 2
  }
  void thread(unsigned i) {
    if (i == 0) {
      RL_ASSERT(tree.erase(at(2)));
      RL_ASSERT(tree.erase(at(2)));
      RL_ASSERT(tree.erase(at(1)));
    } else if (i == 1) {
      tree.insert(at(2));
      assert_found(tree, at(3));
    } else {
      const std::vector<key> all = everything(tree);
      RL_ASSERT(count(all, at(3)) == 1);
      RL_ASSERT(count(all, at(2)) >= 1 && count(all, at(2)) <= 4);
    }
  }
  void after() { assert_final(tree, {at(2), at(2), at(3)}); }
};

/// Sorted inserts that leave a chain of leaves too deep for the size, so whichever of the two
/// next sorted inserts counts itself first rebuilds the subtree (locking its leaves, publishing a
/// balanced copy, retiring and reclaiming the old nodes) while the other inserts into it and a
/// third thread queries.
struct rebuild_vs_insert_query : rl::test_suite<rebuild_vs_insert_query, 3> {
  static constexpr int sorted = 28;  // with leaves of 2, the 29th sorted insert is too deep
  cknn_model::shadow_memory shadow;
  model_tree<2> tree;
  rl::atomic<int> inserted{0};
  void before() {
    for (int x = 1; x <= sorted; ++x) tree.insert(at(x));
  }
  void thread(unsigned i) {
    if (i == 1) {
      const bool synced = inserted.load(rl::mo_acquire) == 1;
      assert_found(tree, at(1));
      if (synced) assert_found(tree, at(sorted + 1));
      assert_found(tree, at(sorted / 2));  // stays, across the rebuild
      assert_found(tree, at(sorted));
    } else {
      const key mine = at(sorted + 1 + i / 2);
      tree.insert(mine);  // lands too deep: rebuilds
      if (i == 0) inserted.store(1, rl::mo_release);
      assert_found(tree, mine);
    }
  }
  void after() {
    std::vector<key> expected;
    for (int x = 1; x <= sorted + 2; ++x) expected.push_back(at(x));
    assert_final(tree, expected);
    RL_ASSERT(cknn::stats(tree).rebuilds >= 1);
  }
};

/// Erases that leave the tree sparse, so one of them surveys it and rebuilds the decayed subtree,
/// racing a query and an insert.
struct erase_rebuild_vs_query : rl::test_suite<erase_rebuild_vs_query, 3> {
  static constexpr int n = 12, erased = 8;  // leaves of 2: the 8th erase rebuilds
  cknn_model::shadow_memory shadow;
  model_tree<2> tree;
  rl::atomic<int> erasing_done{0};
  void before() {
    for (int i = 0; i < n; ++i) tree.insert(at(i * 5 % n));
  }
  void thread(unsigned i) {
    if (i == 0) {
      for (int x = 0; x < erased; ++x) RL_ASSERT(tree.erase(at(x)));
      erasing_done.store(1, rl::mo_release);
    } else if (i == 1) {
      const bool synced = erasing_done.load(rl::mo_acquire) == 1;
      const std::vector<key> all = everything(tree);
      for (int x = erased; x < n; ++x) RL_ASSERT(count(all, at(x)) == 1);  // never erased
      if (synced)
        for (int x = 0; x < erased; ++x) RL_ASSERT(count(all, at(x)) == 0);
      assert_found(tree, at(n - 1));
    } else {
      tree.insert(at(0, 1));
      assert_found(tree, at(0, 1));
    }
  }
  void after() {
    std::vector<key> expected{at(0, 1)};
    for (int x = erased; x < n; ++x) expected.push_back(at(x));
    assert_final(tree, expected);
    RL_ASSERT(cknn::stats(tree).rebuilds >= 1);
  }
};

/// A bulk insert into an empty tree (built off to the side, published with one store) racing a
/// single insert and a query.
struct bulk_vs_insert_query : rl::test_suite<bulk_vs_insert_query, 3> {
  cknn_model::shadow_memory shadow;
  model_tree<2> tree;
  rl::atomic<int> bulk_done{0};
  void thread(unsigned i) {
    if (i == 0) {
      const std::vector<key> batch{at(1), at(2), at(3), at(4)};
      tree.insert(batch);
      bulk_done.store(1, rl::mo_release);
    } else if (i == 1) {
      tree.insert(at(0, 1));
      assert_found(tree, at(0, 1));
    } else {
      const bool synced = bulk_done.load(rl::mo_acquire) == 1;
      const std::vector<key> all = everything(tree);
      assert_exact(all, {at(1), at(2), at(3), at(4), at(0, 1)});
      if (synced)
        for (int x = 1; x <= 4; ++x) assert_found(tree, at(x));
    }
  }
  void after() { assert_final(tree, {at(1), at(2), at(3), at(4), at(0, 1)}); }
};

/// The reclaimer alone: a reader that entered before a node was unlinked keeps it alive; the
/// writer unlinks, retires and collects; nothing is freed while a reader that can reach it is
/// inside, and everything is freed by the end.
struct object : cknn::detail::retired_link {
  int payload = 0;
};
struct reclaim_vs_reader : rl::test_suite<reclaim_vs_reader, 2> {
  using reclaimer = cknn::detail::reclaimer<cknn_model::relacy_atomics>;
  cknn_model::shadow_memory shadow;
  reclaimer r{&free_object, nullptr};
  cknn_model::model_atomic<object*> shared{nullptr};
  static object* make(int v) {
    auto* o = new object;
    cknn_model::shadow_memory::allocated(o, sizeof(object));
    cknn_model::shadow_memory::written(&o->payload, sizeof(int));
    o->payload = v;
    return o;
  }
  static void free_object(cknn::detail::retired_link* p, const void*) {
    cknn_model::shadow_memory::freed(p, sizeof(object));
    delete static_cast<object*>(p);
  }
  void before() { shared.store(make(1), std::memory_order_relaxed); }
  void thread(unsigned i) {
    if (i == 0) {
      object* old = shared.exchange(make(2), std::memory_order_acq_rel);  // unlink
      r.retire(old);
      r.collect();
      r.collect();
    } else {
      for (int round = 0; round < 2; ++round) {
        const reclaimer::guard g(r);
        object* o = shared.load(std::memory_order_acquire);
        cknn_model::shadow_memory::read(&o->payload, sizeof(int));
        RL_ASSERT(o->payload == 1 || o->payload == 2);
      }
    }
  }
  void after() {
    r.drain();
    free_object(shared.load(std::memory_order_relaxed), nullptr);
  }
};

struct scenario {
  const char* name;
  bool (*run)(const rl::test_params&);
};

template <class Suite>
bool run(const rl::test_params& p) {
  rl::test_params q = p;
  return rl::simulate<Suite>(q);
}

const scenario scenarios[] = {
    {"append_vs_query", &run<append_vs_query>},
    {"split_vs_query", &run<split_vs_query>},
    {"for_each_vs_inner_split", &run<for_each_vs_inner_split>},
    {"two_splits", &run<two_splits>},
    {"erase_compact_vs_query", &run<erase_compact_vs_query>},
    {"erase_ties_vs_insert", &run<erase_ties_vs_insert>},
    {"rebuild_vs_insert_query", &run<rebuild_vs_insert_query>},
    {"erase_rebuild_vs_query", &run<erase_rebuild_vs_query>},
    {"bulk_vs_insert_query", &run<bulk_vs_insert_query>},
    {"reclaim_vs_reader", &run<reclaim_vs_reader>},
};

}  // namespace

int main(int argc, char** argv) {
  rl::test_params p;
  p.iteration_count = argc > 1 ? std::strtoull(argv[1], nullptr, 10) : 20000;
  p.execution_depth_limit = 200000;
  const char* only = argc > 2 ? argv[2] : nullptr;
  if (argc > 3 && std::strcmp(argv[3], "bound") == 0) {
    p.search_type = rl::fair_context_bound_scheduler_type;  // every schedule with few preemptions
    p.context_bound = 2;
  }
  int failed = 0, ran = 0;
  for (const scenario& s : scenarios) {
    if (only && std::strcmp(only, s.name) != 0) continue;
    ++ran;
    std::printf("== %s: %llu schedules\n", s.name,
                static_cast<unsigned long long>(p.iteration_count));
    std::fflush(stdout);
    if (!s.run(p)) ++failed, std::printf("== %s: FAILED\n", s.name);
    std::fflush(stdout);
  }
  if (ran == 0) std::printf("no scenario named %s\n", only ? only : "");
  std::printf("== %d of %d scenarios failed\n", failed, ran);
  return failed == 0 && ran > 0 ? 0 : 1;
}
