#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/rebuild.hpp -- balanced (re)building of kd-tree subtrees under concurrency.
//
// `subtree_builder` adds to the node store what rebuilds a subtree: `build` makes a balanced
// subtree (each split at the leaf boundary nearest the median, every leaf but one full) from a
// set of stored values or of new ones (bulk insert), on one thread or several, `rebuild` replaces
// a live subtree by a balanced copy of its live values while other threads insert, erase and
// query, `rebalance` decides, from an insert's path, which subtree (if any) to rebuild, and
// `note_erased` rebuilds, every so many erases, the subtrees that erases have left sparse or deep.
// Thread contract: `build` touches only the nodes it makes (unshared until published);
// `rebuild`/`rebalance`/`note_erased` may run beside every other operation but one at a time per
// tree (a try-lock, `rebuild_lock_`); they wait only for writers that hold a leaf of the subtree.
//
//   std::vector<link*> path;                    // the insert's root-to-leaf links
//   if (path.size() > depth_limit(n)) rebalance(path, root, n);
#include <algorithm>
#include <array>
#include <bit>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "node_store.hpp"
#include "sync.hpp"

namespace cknn::detail {

template <class T, class Space, class Policy, std::size_t LeafSize>
class subtree_builder : protected node_store<T, Space, Policy, LeafSize> {
 protected:
  using store = node_store<T, Space, Policy, LeafSize>;
  using typename store::scalar;
  using typename store::node;
  using typename store::link;
  using typename store::node_kind;
  using typename store::context_t;
  using store::append;
  using store::append_value;
  using store::arity;
  using store::as_leaf;
  using store::erased;
  using store::key_at;
  using store::layout_;
  using store::link_of;
  using store::live_count;
  using store::make_branch;
  using store::make_leaf;
  using store::make_volume;
  using store::free_node;
  using store::free_subtree;
  using store::region;
  using store::retire;
  using store::space_;

  explicit subtree_builder(Space space) : store(std::move(space)) {}

  // ---- rebalancing (sorted and other adversarial insert orders) --------------------------------
  // Median splits of full leaves keep a tree balanced for random insert orders, but keys that
  // arrive sorted all go to the last leaf, so every split adds a level: the depth grows linearly.
  // An insert that lands deeper than depth_limit(n) rebuilds, scapegoat-style, the lowest ancestor
  // subtree that is itself too deep for its size and whose rebuilt height brings the leaf within
  // the limit. Rebuilding locks every leaf of the subtree (waiting only for inserts that hold one),
  // builds a balanced copy, publishes it with one release store ([rebuild.publish]) and retires
  // the old nodes; queries never wait and read the old or the new subtree, which hold the same
  // values. One rebuild at a time (try-lock; a deep insert that finds one running skips).

  static std::size_t log2_ceil(std::size_t x) noexcept { return static_cast<std::size_t>(std::bit_width(x)); }
  /// Depth (links from the root) an insert may reach before it triggers a rebuild.
  static std::size_t depth_limit(std::size_t n) noexcept { return 2 * log2_ceil(n / LeafSize + 1) + 6; }
  /// Most values a built leaf receives (rebuilds and bulk inserts alike). Full: rebuilds come from
  /// sorted streams and from erase surveys, whose leaves mostly never receive another key (3/4-full leaves measured 0.5 mean fill and 25% more time on
  /// 10^6 sorted keys on a line); a rebuilt leaf that does receive one simply splits.
  static constexpr std::size_t rebuilt_fill = LeafSize;

  /// Live values below n (a heuristic while inserts run).
  std::size_t count_below(const node* n) const noexcept {
    if (n->kind == node_kind::leaf) return live_count(n);
    std::size_t total = 0;
    for (std::size_t c = 0; c < arity(n); ++c)
      total += count_below(link_of(n, c)->child.load(std::memory_order_acquire));  // [child.read]
    return total;
  }

  /// Rebuilds the subtree that brings the last link of `path` (an insert's root-to-leaf links,
  /// `root` first) within depth_limit(n), if there is one. Never throws: a rebuild only restores
  /// speed, so when memory runs out the tree simply stays as it is.
  void rebalance(const std::vector<link*>& path, const link* root, std::size_t n) noexcept {
    std::unique_lock one_rebuild(rebuild_lock_, std::try_to_lock);
    if (!one_rebuild.owns_lock()) return;
    try {
      rebalance_locked(path, root, n);
    } catch (...) {  // std::bad_alloc from the scratch vectors; nothing was changed
    }
  }
  void rebalance_locked(const std::vector<link*>& path, const link* root, std::size_t n) {
    // The path is still linked iff each link lies in the node its predecessor holds (only rebuilds
    // replace branches, and they are serialised by rebuild_lock_). The nodes are not freed: this
    // insert's read guard is still held.
    if (path.empty() || path.front() != root) return;
    std::vector<const node*> nodes(path.size());
    for (std::size_t i = 0; i < path.size(); ++i) {
      nodes[i] = path[i]->child.load(std::memory_order_acquire);  // [child.read]
      if (i + 1 < path.size()) {
        bool linked = false;
        for (std::size_t c = 0; c < arity(nodes[i]); ++c) linked = linked || link_of(nodes[i], c) == path[i + 1];
        if (!linked) return;
      }
    }
    const std::size_t limit = depth_limit(n);
    std::size_t total = count_below(nodes.back());
    for (std::size_t i = path.size() - 1; i-- > 0;) {
      for (std::size_t c = 0; c < arity(nodes[i]); ++c)
        if (link_of(nodes[i], c) != path[i + 1])
          total += count_below(link_of(nodes[i], c)->child.load(std::memory_order_acquire));
      const std::size_t height = path.size() - 1 - i;
      const std::size_t balanced = log2_ceil(total / rebuilt_fill + 1) + 1;
      if (height > 2 * balanced && i + balanced <= limit) {
        rebuild(*path[i]);
        return;
      }
    }
  }

  /// Replaces the subtree below link l by a balanced one holding the same live values. If memory
  /// runs out (or a value's copy throws), unlocks what it locked and leaves the subtree as it was.
  void rebuild(link& l) noexcept {
    std::vector<node*> old_leaves, old_branches;
    std::vector<const node*> from;
    std::vector<std::uint32_t> index;
    node* fresh = nullptr;
    try {
      lock_leaves(l, old_leaves, old_branches);
      // Every leaf is locked: no insert or erase can change the values below l now.
      for (node* leaf : old_leaves) {
        const std::uint32_t m = as_leaf(leaf).size.load(std::memory_order_relaxed);  // guarded by its lock
        for (std::uint32_t i = 0; i < m; ++i)
          if (!erased(leaf, i)) from.push_back(leaf), index.push_back(i);
      }
      std::vector<scalar> rps(from.size() * layout_.rp);
      for (std::size_t e = 0; e < from.size(); ++e)
        space_.to_region_point(key_at(from[e], index[e]), rps.data() + e * layout_.rp);
      const build_input in{from, index, rps};
      // l's region already holds every key below it: the new subtree's root does not grow it.
      fresh = build_all(in, from.size(), l.context, nullptr);
    } catch (...) {  // out of memory or a throwing copy: keep the old subtree, which is intact
      for (node* leaf : old_leaves) as_leaf(leaf).lock.unlock();
      return;
    }
    // [rebuild.publish] release: the balanced subtree is complete; pairs with [child.read]. It
    // holds exactly the old subtree's live values, so no insert or erase linearizes here.
    l.child.store(fresh, std::memory_order_release);
    rebuilds_.fetch_add(1, std::memory_order_relaxed);  // [stats.count]
    for (node* leaf : old_leaves) {
      // [leaf.replaced] release: a writer that acquires true restarts from the root and then
      // loads the new subtree (the store above is sequenced before this one).
      as_leaf(leaf).replaced.store(true, std::memory_order_release);
    }
    for (auto* list : {&old_leaves, &old_branches})
      for (node* n : *list) retire(n);
  }

  // ---- tightening after erases -----------------------------------------------------------------
  // Erases only mark slots, and leaves never merge, so a subtree whose keys were erased keeps its
  // leaves, branches and regions. Every `live / tighten_period` erases (counted tree-wide by
  // note_erased), one erase surveys the tree and rebuilds -- with `rebuild`, so under the same
  // locks, publication and retry protocol as a too-deep subtree -- every maximal subtree that has
  // decayed: fewer than min_fill of its leaves' slots live, or more than twice as tall as a
  // balanced subtree of its live values. The rebuilt subtree holds only live values in full
  // leaves, with regions tight around them below its link (the link itself keeps its region: an
  // insert may be growing it). Cost: a survey reads every leaf's size and marks once per live / tighten_period erases,
  // and each rebuilt subtree had lost at least half its slots to erases or empty leaves since it
  // was built, so both are amortised over the erases that caused them.

  /// A survey visits the tree once every live / tighten_period erases.
  static constexpr std::size_t tighten_period = 4;
  /// A subtree of several leaves is rebuilt once fewer than min_fill_num / min_fill_den of its
  /// slots hold live values (a tree grown by inserts alone fills about 0.7 of them).
  static constexpr std::size_t min_fill_num = 1, min_fill_den = 2;

  struct shape {
    std::size_t live = 0, leaves = 0, height = 0;  // height in nodes
  };
  static bool decayed(const shape& s) noexcept {
    const bool sparse = s.live * min_fill_den < s.leaves * LeafSize * min_fill_num;
    // More than twice as tall as a balanced subtree of its live values, as rebalance judges an
    // ancestor: the front of a sorted insert stream (a sliding window) grows that deep between
    // surveys. Four levels more (the rule before) let a sliding window at 10^4 values run 1-nearest
    // queries 1.3x slower than a fresh tree (depth 20 against 12); at this bound, 1.1x (depth 16).
    const bool deep = s.height > 2 * (log2_ceil(s.live / rebuilt_fill + 1) + 1);
    return s.leaves > 1 && (sparse || deep);
  }

  /// Counts `count` completed erases; once enough have accumulated since the last survey (and no
  /// rebuild runs), surveys the tree below `root` and rebuilds its decayed subtrees; returns
  /// whether it surveyed (the caller then calls reclaimer_.collect() once it has left its read
  /// guard, which it holds here). Never throws: a survey only restores speed and memory.
  bool note_erased(std::size_t count, link& root, std::size_t live) noexcept {
    // [tighten.count] relaxed: a heuristic trigger; nothing is published through it, and an
    // increment lost to the reset below only delays the next survey.
    const std::size_t since = erased_since_tighten_.fetch_add(count, std::memory_order_relaxed) + count;
    if (since < std::max(live / tighten_period, 4 * LeafSize)) return false;
    std::unique_lock one_rebuild(rebuild_lock_, std::try_to_lock);
    if (!one_rebuild.owns_lock()) return false;
    erased_since_tighten_.store(0, std::memory_order_relaxed);  // [tighten.count]
    try {
      std::vector<link*> rebuild_at;
      survey(root, rebuild_at);
      // Disjoint subtrees; their links lie in branches that only a rebuild could replace, and
      // this thread holds rebuild_lock_.
      for (link* l : rebuild_at) rebuild(*l);
    } catch (...) {  // std::bad_alloc from the list; what was rebuilt so far stays rebuilt
    }
    return true;
  }
  /// The shape below link l (a heuristic while writers run); appends to `rebuild_at` the links of
  /// the maximal decayed subtrees.
  shape survey(link& l, std::vector<link*>& rebuild_at) const {
    const node* n = l.child.load(std::memory_order_acquire);  // [child.read]
    if (n->kind == node_kind::leaf) return {live_count(n), 1, 1};
    const std::size_t below = rebuild_at.size();
    shape s;
    for (std::size_t c = 0; c < arity(n); ++c) {
      const shape t = survey(*link_of(n, c), rebuild_at);
      s.live += t.live, s.leaves += t.leaves, s.height = std::max(s.height, t.height);
    }
    ++s.height;
    if (decayed(s)) {  // this subtree replaces the decayed ones found inside it
      rebuild_at.resize(below);
      rebuild_at.push_back(&l);
    }
    return s;
  }

  /// Locks every leaf below link l, following splits that publish while it walks.
  void lock_leaves(link& l, std::vector<node*>& leaves, std::vector<node*>& branches) {
    for (;;) {
      node* n = l.child.load(std::memory_order_acquire);  // [child.read]
      if (n->kind != node_kind::leaf) {
        branches.push_back(n);
        for (std::size_t c = 0; c < arity(n); ++c) lock_leaves(*link_of(n, c), leaves, branches);
        return;
      }
      if (as_leaf(n).lock.try_lock()) {  // [lock.acquire]; a leaf this finds locked forever has
        try {                            // been split or compacted: the link shows its replacement
          leaves.push_back(n);
        } catch (...) {  // not recorded, so the caller could not unlock it: unlock it here
          as_leaf(n).lock.unlock();
          throw;
        }
        return;
      }
      cpu_relax();
    }
  }

  /// Entries of a rebuild: entry e is slot index[e] of leaf[e].
  struct build_input {
    const std::vector<const node*>& leaf;
    const std::vector<std::uint32_t>& index;
    const std::vector<scalar>& rps;  // entry e's region point at e * layout_.rp
  };
  /// Entries of a bulk insert: entry e is value[e] with stored key key + e * layout_.dim.
  struct value_input {
    const T* value;
    const scalar* key;
    const scalar* rps;  // entry e's region point at e * layout_.rp
  };
  const scalar* region_points(const build_input& in) const noexcept { return in.rps.data(); }
  const scalar* region_points(const value_input& in) const noexcept { return in.rps; }
  void append_entry(node* leaf, const build_input& in, std::uint32_t e) const {
    append(leaf, nullptr, in.leaf[e], in.index[e]);
  }
  void append_entry(node* leaf, const value_input& in, std::uint32_t e) const {
    append_value(leaf, in.value[e], in.key + std::size_t{e} * layout_.dim);
  }

  // A build keeps its entries in position order: the entries of a subtree under construction
  // lie at consecutive positions, each with a copy of its region point, so that every pass over
  // a subtree's entries reads memory in order. A split writes its children's entries, each side
  // at consecutive positions within the node's own, into the other of two generations of
  // buffers; the generation it read from is then dead over those positions (its writer, the
  // split above, has handed them on), and the children's splits write there in turn. Sibling
  // subtrees own disjoint positions, so threads that build them share nothing.
  // (Selecting through indices into the input's region points instead read them all over
  // memory, which took most of a bulk build of 10^6 R^3 keys.)
  struct build_entries {
    std::unique_ptr<std::uint32_t[]> id[2];  // the input entry at each position
    std::unique_ptr<scalar[]> rps[2];        // its region point, at position * layout_.rp
    std::unique_ptr<std::pair<scalar, std::uint32_t>[]> keyed;  // a split's (coordinate, position)
  };
  /// One generation: entry id[p] of the input (p itself where id is null) at position p.
  struct generation {
    const std::uint32_t* id;
    const scalar* rps;
  };

  /// Entries from which a binary split hands its second half to another thread: below this, a
  /// thread start costs more than the half it would take.
  static constexpr std::size_t parallel_build_min = std::size_t{1} << 14;

  /// A balanced subtree over all m entries of `in` (a build_input or value_input), whose link
  /// lies in context ctx; grows `into` (if any) with the entries. Runs on up to `threads`
  /// threads (binary splits of at least parallel_build_min entries build their halves at once).
  /// Frees what it made if anything throws.
  template <class Input>
  node* build_all(const Input& in, std::size_t m, const context_t& ctx, link* into, std::size_t threads = 1) const {
    build_entries scratch;
    if (m > rebuilt_fill) {  // a leaf reads the input directly
      // Uninitialised: every element is written before it is read (zeroing them was a
      // measurable share of a bulk build, 2% of its instructions on 10^6 R^3 keys).
      for (int g = 0; g < 2; ++g) {
        scratch.id[g] = std::make_unique_for_overwrite<std::uint32_t[]>(m);
        scratch.rps[g] = std::make_unique_for_overwrite<scalar[]>(m * layout_.rp);
      }
      scratch.keyed = std::make_unique_for_overwrite<std::pair<scalar, std::uint32_t>[]>(m);
    }
    return build(in, scratch, generation{nullptr, region_points(in)}, 0, 0, m, ctx, into, threads);
  }

  /// The subtree over positions [lo, hi) of generation `from`, whose link lies in context ctx;
  /// its splits write generation next (0 or 1) of `scratch`. Otherwise as build_all.
  template <class Input>
  node* build(const Input& in, build_entries& scratch, generation from, int next, std::size_t lo, std::size_t hi,
              const context_t& ctx, link* into, std::size_t threads) const {
    const std::size_t m = hi - lo;
    auto rp = [&](std::size_t p) { return from.rps + p * layout_.rp; };
    auto entry = [&](std::size_t p) { return from.id ? from.id[p] : static_cast<std::uint32_t>(p); };
    // The entries' region, once, in plain cells (nothing here is shared): it sets `into` and
    // chooses the split.
    const auto cells = std::make_unique<cell<scalar, false>[]>(layout_.region_cells);
    {
      context_t discarded = ctx;  // region_clear also resets a context
      space_.region_clear(cells.get(), discarded.data());
    }
    for (std::size_t p = lo; p < hi; ++p) space_.region_grow(cells.get(), ctx.data(), rp(p));
    if (into)  // unshared until published: plain copies of the cells
      for (std::size_t c = 0; c < layout_.region_cells; ++c)
        region(into)[c].store(cells[c].load(std::memory_order_relaxed), std::memory_order_relaxed);
    if (m <= rebuilt_fill) {
      node* leaf = make_leaf();
      try {
        for (std::size_t p = lo; p < hi; ++p) append_entry(leaf, in, entry(p));
      } catch (...) {
        free_node(leaf);
        throw;
      }
      return leaf;
    }
    std::uint32_t* const to_id = scratch.id[next].get();
    scalar* const to_rps = scratch.rps[next].get();
    const generation to{to_id, to_rps};  // what the children read: these, once written
    auto move_to = [&](std::size_t p, std::size_t q) {  // the entry at position p of `from` to q of `to`
      to_id[q] = entry(p);
      std::copy(rp(p), rp(p) + layout_.rp, to_rps + q * layout_.rp);
    };
    auto child = [&](std::size_t clo, std::size_t chi, link* l, std::size_t t) {
      return build(in, scratch, to, 1 - next, clo, chi, l->context, l, t);
    };
    const std::size_t axis = space_.best_split(cells.get(), ctx.data()).axis;
    node* n = nullptr;
    try {
      if (space_.kind_of(axis) == split_kind::volume) {
        std::array<std::size_t, 5> start{};  // volume v's positions: [lo + start[v], lo + start[v + 1])
        for (std::size_t p = lo; p < hi; ++p) ++start[static_cast<std::size_t>(space_.volume(axis, rp(p))) + 1];
        for (std::size_t v = 1; v < 5; ++v) start[v] += start[v - 1];
        std::array<std::size_t, 4> fill{start[0], start[1], start[2], start[3]};
        for (std::size_t p = lo; p < hi; ++p) move_to(p, lo + fill[static_cast<std::size_t>(space_.volume(axis, rp(p)))]++);
        n = make_volume(axis, ctx);
        for (std::size_t v = 0; v < 4; ++v) {
          link* l = link_of(n, v);
          l->child.store(child(lo + start[v], lo + start[v + 1], l, threads), std::memory_order_relaxed);  // unshared
        }
        return n;
      }
      // Full leaves: the first half takes ceil(leaves / 2) leaves' worth of entries, so every leaf
      // but the last is full (a median split leaves 0.5-1.0 of each leaf used, and a tree whose
      // rebuilds come out 0.6 full is surveyed as sparse again after a few erases: sliding-window
      // churn at 10^4 rebuilt the whole tree every survey, 1.2 us per erase + insert against 0.55).
      const std::size_t leaves = (m + rebuilt_fill - 1) / rebuilt_fill;
      const std::size_t half = rebuilt_fill * ((leaves + 1) / 2);
      std::pair<scalar, std::uint32_t>* const keyed = scratch.keyed.get() + lo;
      for (std::size_t p = lo; p < hi; ++p) keyed[p - lo] = {space_.coordinate(axis, rp(p)), static_cast<std::uint32_t>(p)};
      std::nth_element(keyed, keyed + half, keyed + m, [](const auto& x, const auto& y) { return x.first < y.first; });
      const scalar high = keyed[half].first;
      scalar low = keyed[0].first;
      for (std::size_t i = 1; i < half; ++i) low = std::max(low, keyed[i].first);
      for (std::size_t i = 0; i < m; ++i) move_to(keyed[i].second, lo + i);
      n = make_branch(axis, std::clamp(low + (high - low) / 2, low, high), ctx);
      const std::size_t mid = lo + half;
      if (threads > 1 && m >= parallel_build_min) {
        // The second half on a thread of its own; both halves write disjoint, unshared nodes.
        const std::size_t left_threads = threads / 2;
        node* right = nullptr;
        std::exception_ptr right_error;
        std::thread other([&] {
          try {
            right = child(mid, hi, link_of(n, 1), threads - left_threads);
          } catch (...) {
            right_error = std::current_exception();
          }
        });  // if it cannot start, std::system_error propagates before anything was built
        node* left = nullptr;
        std::exception_ptr left_error;
        try {
          left = child(lo, mid, link_of(n, 0), left_threads);
        } catch (...) {
          left_error = std::current_exception();
        }
        other.join();  // the thread's nodes and region cells happen before this returns
        link_of(n, 0)->child.store(left, std::memory_order_relaxed);  // unshared
        link_of(n, 1)->child.store(right, std::memory_order_relaxed);
        if (left_error) std::rethrow_exception(left_error);
        if (right_error) std::rethrow_exception(right_error);
        return n;
      }
      link_of(n, 0)->child.store(child(lo, mid, link_of(n, 0), 1), std::memory_order_relaxed);  // unshared
      link_of(n, 1)->child.store(child(mid, hi, link_of(n, 1), 1), std::memory_order_relaxed);
      return n;
    } catch (...) {
      if (n) free_subtree(n);  // children stored so far; unset links hold null
      throw;
    }
  }

  spin_lock rebuild_lock_;  // one rebuild at a time (see rebalance, note_erased)
  typename store::template cell<std::size_t> rebuilds_{0};  // [stats.count]: rebuilt subtrees
  // [tighten.count]: erases since the last survey (see note_erased); relaxed, a heuristic.
  typename store::template cell<std::size_t> erased_since_tighten_{0};
};

}  // namespace cknn::detail
