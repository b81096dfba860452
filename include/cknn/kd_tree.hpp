#pragma once
// cknn/kd_tree.hpp -- the concurrent batched kd-tree (the paper's Algorithms 1-4).
//
// A kd-tree whose leaves batch up to LeafSize values and split at the median of the axis of
// largest weighted extent when full; SO(3) axes split first into four volumes, then by planes
// through the origin. Every node keeps the tight region of the keys below it, grown by inserts, and
// queries prune a node when the region's lower bound cannot beat the results so far.
//
// Thread contract (Policy = concurrent, the default):
//   - insert, nearest, within, for_each, size and empty may all overlap, from any threads.
//   - Queries are wait-free: no lock, no retry loop. An insert waits only while another insert
//     holds the leaf it needs (a per-leaf spin lock; rare, paper Lemma 4).
//   - Every operation but clear is wait-free apart from that lock: entering and leaving the
//     reclamation phase (detail/reclaim.hpp) is a fixed handful of atomic operations.
//   - Visibility: once insert(v) has returned in thread A, every query that happens after that
//     return (e.g. after A published it with a release store that B acquired) can find v; a value
//     a query has found, every later query of the same thread finds (Lemma 3). A query never
//     returns a value that was not inserted, and every distance it returns is exact.
//   - size() counts completed inserts; during concurrent inserts it may briefly lag what queries
//     can already see.
//   - clear(), assignment and destruction are never thread-safe.
//   - Memory: a leaf replaced by a split is retired, not freed at once, because readers may still
//     be inside it; it is freed once every operation that could have reached it has finished
//     (detail/reclaim.hpp), so memory stays within a few hundred leaves of the single-thread tree.
// Policy = locked takes a std::shared_mutex (exclusive for insert, shared for queries); Policy =
// single_thread synchronises nothing. Both free replaced leaves at once.
//
//   cknn::kd_tree<std::tuple<Eigen::Vector3d, Eigen::Quaterniond>, cknn::se3<>> tree{{1.0, 100.0}};
//   tree.insert({p, q});                 // from any thread
//   auto best = tree.nearest({p2, q2});  // std::optional<neighbor<...>>
#include <algorithm>
#include <array>
#include <bit>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <new>
#include <optional>
#include <shared_mutex>
#include <stdexcept>
#include <string>
#include <tuple>
#include <type_traits>
#include <utility>
#include <vector>

#include "detail/reclaim.hpp"
#include "detail/results.hpp"
#include "detail/sync.hpp"
#include "neighbor.hpp"
#include "policy.hpp"
#include "space.hpp"

namespace cknn {
namespace detail {
/// Whether values of T can be compared with ==; tuples only if every element can (the standard
/// tuple's operator== is unconstrained, so the concept alone would say yes for Eigen quaternions).
template <class T>
struct comparable : std::bool_constant<std::equality_comparable<T>> {};
template <class... E>
struct comparable<std::tuple<E...>> : std::bool_constant<(comparable<E>::value && ...)> {};
}  // namespace detail

/// Shape of a tree, for tests and benchmarks (taken while no insert runs).
struct tree_stats {
  std::size_t values = 0;          ///< stored values
  std::size_t leaves = 0;          ///< reachable leaves
  std::size_t branches = 0;        ///< reachable binary and volume branches
  std::size_t retired_leaves = 0;  ///< replaced leaves kept for concurrent readers
  std::size_t depth = 0;           ///< longest root-to-leaf path, in nodes
  std::size_t bytes = 0;           ///< node memory, retired leaves included
  double mean_leaf_fill = 0;       ///< values per reachable leaf / LeafSize
  std::size_t lock_waits = 0;      ///< inserts that found their leaf locked at least once (Lemma 4)
  std::size_t rebuilds = 0;        ///< subtrees rebuilt because inserts landed too deep
};

template <class T, class Space, class KeyOf = std::identity, class Policy = concurrent,
          std::size_t LeafSize = 8>
class kd_tree {
  static_assert(space<Space>, "cknn: Space does not satisfy cknn::space (see cknn/space.hpp)");
  static_assert(std::is_copy_constructible_v<T>, "cknn: stored values must be copyable");
  static_assert(LeafSize >= 2 && LeafSize <= 4096, "cknn: LeafSize must be in [2, 4096]");
  static_assert(std::is_invocable_v<const KeyOf&, const T&>,
                "cknn: KeyOf must be callable on a const T& and return the key");

  using traits = detail::policy_traits<Policy>;
  using scalar = typename Space::scalar;
  template <class X>
  using cell = typename traits::template cell_type<X>;

 public:
  using value_type = T;
  using space_type = Space;
  using key_type = typename Space::key_type;
  using distance_type = typename Space::distance_type;
  using neighbor_type = neighbor<T, distance_type>;
  static constexpr std::size_t leaf_size = LeafSize;

  /// Throws: whatever Space's and KeyOf's copy constructors throw; std::bad_alloc.
  explicit kd_tree(Space space = {}, KeyOf key_of = {})
      : space_(std::move(space)),
        key_of_(std::move(key_of)),
        layout_(space_),
        root_context_(root_context(space_)) {
    root_.store(make_leaf(root_context_), std::memory_order_relaxed);  // before any sharing
  }
  kd_tree(const kd_tree&) = delete;
  kd_tree& operator=(const kd_tree&) = delete;
  ~kd_tree() {
    reclaimer_.drain();
    free_subtree(root_.load(std::memory_order_relaxed));
  }

  /// Inserts a copy of value. Thread-safe under concurrent and locked.
  /// Throws: std::invalid_argument if value's key is invalid for the space (non-finite, wrong
  /// size, non-unit quaternion); the tree is unchanged. std::bad_alloc; the tree holds the same
  /// values (regions on value's path may have grown, which only loosens bounds).
  void insert(const T& value) {
    detail::scratch<scalar> flat(layout_.dim), rp(layout_.rp);
    space_.encode(std::invoke(key_of_, value), flat.data());  // validates: throws before any change
    space_.to_region_point(flat.data(), rp.data());
    std::lock_guard guard(structure_lock_);
    const read_guard reading(reclaimer_);  // the insert reads nodes a split may replace
    std::vector<child_ptr*>& path = path_buffer();
    insert_encoded(value, flat.data(), rp.data(), path);
    // [size.count] relaxed: a statistic; nothing is published through it.
    const std::size_t n = size_.fetch_add(1, std::memory_order_relaxed) + 1;
    if (path.size() > depth_limit(n)) rebalance(path);  // sorted or adversarial input
  }

  /// Number of values whose insert has completed.
  std::size_t size() const noexcept { return size_.load(std::memory_order_relaxed); }  // [size.count]
  bool empty() const noexcept { return size() == 0; }
  const Space& space() const noexcept { return space_; }

  /// The nearest value, or nullopt if the tree is empty. Wait-free under concurrent.
  /// Throws: std::invalid_argument for an invalid key.
  std::optional<neighbor_type> nearest(const key_type& key) const {
    detail::scratch<scalar> q(layout_.dim);
    space_.encode(key, q.data());
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    detail::nearest_one<Space, T> set;
    search(q.data(), set);
    return set.finish(space_);
  }
  /// The k nearest values, sorted by distance, into out (cleared first; capacity reused).
  /// Throws: std::invalid_argument for an invalid key.
  void nearest(const key_type& key, std::size_t k, std::vector<neighbor_type>& out) const {
    nearest(key, k, std::numeric_limits<distance_type>::infinity(), out);
  }
  /// The k nearest values at distance <= radius, sorted, into out.
  /// Throws: std::invalid_argument for an invalid key or a negative or NaN radius.
  void nearest(const key_type& key, std::size_t k, distance_type radius,
               std::vector<neighbor_type>& out) const {
    detail::check_radius(radius);
    detail::scratch<scalar> q(layout_.dim);
    space_.encode(key, q.data());
    out.clear();
    if (k == 0) return;
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    detail::k_nearest<Space, T> set{space_, k, radius, out};
    search(q.data(), set);
    set.finish();
  }
  /// Every value at distance <= radius, sorted, into out.
  /// Throws: std::invalid_argument for an invalid key or a negative or NaN radius.
  void within(const key_type& key, distance_type radius, std::vector<neighbor_type>& out) const {
    detail::check_radius(radius);
    detail::scratch<scalar> q(layout_.dim);
    space_.encode(key, q.data());
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    detail::within_radius<Space, T> set{space_, radius, out};
    search(q.data(), set);
    set.finish();
  }

  /// Removes one stored value equal to `value` -- the same stored key and, where T has an
  /// operator==, an equal value -- found through its key; returns whether there was one. Thread-safe under concurrent (beside inserts, queries and other erases) and locked.
  /// Once it has returned true, no query returns the removed value and size() counts it out; its
  /// slot is reclaimed when its leaf next fills up (the leaf is compacted or split without it).
  /// Expected cost: one descent, plus one leaf lock.
  /// Throws: std::invalid_argument for an invalid key (the tree is unchanged).
  bool erase(const T& value) {
    detail::scratch<scalar> q(layout_.dim);
    space_.encode(std::invoke(key_of_, value), q.data());
    std::lock_guard guard(structure_lock_);
    const read_guard reading(reclaimer_);
    for (;;) {
      const erase_result r = erase_below(root_, q.data(), value);
      if (r == erase_result::retry) continue;  // a leaf on the way was replaced: descend again
      if (r == erase_result::absent) return false;
      size_.fetch_sub(1, std::memory_order_relaxed);  // [size.count]
      return true;
    }
  }

  /// Calls f(const T&) once for every value in the tree. Safe beside concurrent inserts: every
  /// value inserted before the call is visited once, a concurrent one at most once.
  template <class F>
  void for_each(F&& f) const {
    std::shared_lock guard(structure_lock_);
    const read_guard reading(reclaimer_);
    walk(root_.load(std::memory_order_acquire), f);  // [child.read]
  }

  /// Removes every value. Never thread-safe. Throws: std::bad_alloc (the tree is then empty).
  void clear() {
    node* old = root_.load(std::memory_order_relaxed);
    root_.store(make_leaf(root_context_), std::memory_order_relaxed);  // not shared: no order needed
    reclaimer_.drain();
    free_subtree(old);
    size_.store(0, std::memory_order_relaxed);
  }

  /// Shape and memory of the tree. Not to be called beside inserts.
  tree_stats stats() const {
    tree_stats s;
    stats_of(root_.load(std::memory_order_acquire), 1, s);
    s.retired_leaves = reclaimer_.pending();
    s.lock_waits = lock_waits_.load(std::memory_order_relaxed);  // [stats.count]
    s.rebuilds = rebuilds_.load(std::memory_order_relaxed);
    s.bytes += s.retired_leaves * layout_.leaf_bytes;
    if (s.leaves) s.mean_leaf_fill = double(s.values) / double(s.leaves * LeafSize);
    return s;
  }

  /// Checks the tree's invariants: every region holds the keys below it, every key lies on its
  /// side of every split above it, every key below volume child v lies in volume v, leaves are
  /// within capacity and the values number size(). Not to be called beside inserts.
  /// Throws: std::logic_error describing the first violation.
  void verify() const {
    std::vector<const node*> path;
    std::size_t count = 0;
    verify_node(root_.load(std::memory_order_acquire), path, count);
    if (count != size())
      throw std::logic_error("cknn::kd_tree::verify: " + std::to_string(count) +
                             " values reachable, size() is " + std::to_string(size()));
  }

 private:
  // ---- nodes ---------------------------------------------------------------------------------
  // A node is one allocation: header | region cells | body | (leaves: keys | values). The layout
  // depends on the space's run-time sizes, so offsets live in `layout`, computed once.
  enum class node_kind : std::uint8_t { leaf, branch, volume };
  static constexpr std::size_t context_bytes = std::max<std::size_t>(1, Space::context_size);

  struct node {
    node_kind kind;                                   // immutable
    std::array<std::int8_t, std::max<std::size_t>(1, Space::context_size)> context;  // immutable:
                                                      // SO(3) volumes this region lies in
  };
  using child_ptr = cell<node*>;
  struct branch_body {
    // [child.read]/[branch.publish]: a child is replaced (leaf -> branch) by a release store and
    // read with acquire, so a reader that sees the new branch sees it fully built.
    child_ptr child[2];
    scalar split;        // immutable: child[0] keys have coordinate <= split, child[1] >= split
    std::uint32_t axis;  // immutable
  };
  struct volume_body {
    child_ptr child[4];  // as in branch_body; child v holds the keys of SO(3) volume v
    std::uint32_t axis;  // immutable
  };
  struct leaf_body {
    typename traits::leaf_lock lock;  // held by the inserting thread; forever once replaced
    // [leaf.publish]/[leaf.read]: slots [0, size) are complete and never change again. Written
    // only by the lock holder (release), read by queries (acquire).
    cell<std::uint32_t> size;
    // [erase.mark]/[erase.read]: erased[i] turns true once (under the lock, so never during a
    // split's copy) and never back; queries skip erased slots. Splits drop erased values.
    std::array<cell<bool>, LeafSize> erased;
    // [leaf.replaced]: set (release) by a rebuild after it published the subtree that replaces
    // this leaf's whole subtree; a writer that cannot lock the leaf then restarts from the root.
    cell<bool> replaced;
  };

  static constexpr std::size_t align_up(std::size_t n, std::size_t a) { return (n + a - 1) / a * a; }

  struct layout_t {
    std::size_t dim, rp, region_cells;
    std::size_t region_off, body_off, keys_off, values_off, leaf_bytes, branch_bytes, volume_bytes;
    static constexpr std::size_t align = std::max({alignof(node), alignof(cell<scalar>),
                                                   alignof(branch_body), alignof(volume_body),
                                                   alignof(leaf_body), alignof(T), alignof(scalar)});
    explicit layout_t(const Space& s)
        : dim(s.dimension()), rp(s.region_point_size()), region_cells(s.region_size()) {
      region_off = align_up(sizeof(node), alignof(cell<scalar>));
      const std::size_t region_end = region_off + region_cells * sizeof(cell<scalar>);
      body_off = align_up(region_end, std::max({alignof(branch_body), alignof(volume_body),
                                                alignof(leaf_body)}));
      keys_off = align_up(body_off + sizeof(leaf_body), alignof(scalar));
      values_off = align_up(keys_off + LeafSize * dim * sizeof(scalar), alignof(T));
      leaf_bytes = align_up(values_off + LeafSize * sizeof(T), align);
      branch_bytes = align_up(body_off + sizeof(branch_body), align);
      volume_bytes = align_up(body_off + sizeof(volume_body), align);
    }
  };

  template <class X>
  static X* at(const node* n, std::size_t off) noexcept {
    return std::launder(reinterpret_cast<X*>(reinterpret_cast<char*>(const_cast<node*>(n)) + off));
  }
  cell<scalar>* region(const node* n) const noexcept { return at<cell<scalar>>(n, layout_.region_off); }
  branch_body& as_branch(const node* n) const noexcept { return *at<branch_body>(n, layout_.body_off); }
  volume_body& as_volume(const node* n) const noexcept { return *at<volume_body>(n, layout_.body_off); }
  leaf_body& as_leaf(const node* n) const noexcept { return *at<leaf_body>(n, layout_.body_off); }
  scalar* keys(const node* n) const noexcept { return at<scalar>(n, layout_.keys_off); }
  T* values(const node* n) const noexcept { return at<T>(n, layout_.values_off); }
  scalar* key(const node* leaf, std::size_t i) const noexcept { return keys(leaf) + i * layout_.dim; }

  using context_t = std::array<std::int8_t, context_bytes>;

  /// The context of a region that lies in no SO(3) volume: what region_clear writes.
  static context_t root_context(const Space& s) {
    const auto cells = std::make_unique<cell<scalar>[]>(s.region_size());
    context_t ctx{};
    s.region_clear(cells.get(), ctx.data());
    return ctx;
  }

  /// A node of the given kind with an empty region in context ctx; the caller constructs its body.
  node* make_node(node_kind kind, std::size_t bytes, const context_t& ctx) const {
    void* mem = ::operator new(bytes, std::align_val_t{layout_t::align});
    node* n = ::new (mem) node{kind, ctx};
    cell<scalar>* r = region(n);
    for (std::size_t i = 0; i < layout_.region_cells; ++i) ::new (r + i) cell<scalar>();
    context_t discarded = ctx;  // region_clear also resets a context; n keeps the one it was given
    space_.region_clear(r, discarded.data());
    return n;
  }
  node* make_leaf(const context_t& ctx) const {
    node* n = make_node(node_kind::leaf, layout_.leaf_bytes, ctx);
    ::new (&as_leaf(n)) leaf_body{};
    return n;
  }

  void free_node(node* n) const noexcept {
    if (n->kind == node_kind::leaf) {
      const std::uint32_t m = as_leaf(n).size.load(std::memory_order_relaxed);  // not shared now
      for (std::uint32_t i = 0; i < m; ++i) values(n)[i].~T();
    }
    // Unsized: clang does not declare sized deallocation unless -fsized-deallocation is given.
    ::operator delete(static_cast<void*>(n), std::align_val_t{layout_t::align});
  }
  void free_subtree(node* n) const noexcept {
    if (!n) return;
    if (n->kind == node_kind::branch) {
      for (auto& c : as_branch(n).child) free_subtree(c.load(std::memory_order_relaxed));
    } else if (n->kind == node_kind::volume) {
      for (auto& c : as_volume(n).child) free_subtree(c.load(std::memory_order_relaxed));
    }
    free_node(n);
  }

  /// Copies a region's cells (the new branch takes over the leaf's region).
  void copy_region(const node* from, node* to) const noexcept {
    const cell<scalar>* a = region(from);
    cell<scalar>* b = region(to);
    for (std::size_t i = 0; i < layout_.region_cells; ++i)
      b[i].store(a[i].load(std::memory_order_relaxed), std::memory_order_relaxed);  // guarded by
      // the leaf lock: only its holder grows the leaf's region; `to` is not yet shared.
  }

  // ---- insert (Algorithms 1-3) -----------------------------------------------------------------
  /// Algorithm 1. Leaves in `path` the slots from the root to the leaf that took the value.
  void insert_encoded(const T& value, const scalar* flat, const scalar* rp, std::vector<child_ptr*>& path) {
    child_ptr* slot = &root_;
    path.clear();
    bool waited = false;
    for (;;) {
      // [child.read] acquire: pairs with [branch.publish]; a branch read here is fully built.
      node* n = slot->load(std::memory_order_acquire);
      path.push_back(slot);
      if (n->kind == node_kind::branch) {
        // [region.grow] before the value is published below, so that any reader that sees the
        // value sees every region on its path containing it (pruning stays a lower bound).
        space_.region_grow(region(n), n->context.data(), rp);
        slot = &as_branch(n).child[follow(as_branch(n), rp)];
        continue;
      }
      if (n->kind == node_kind::volume) {
        space_.region_grow(region(n), n->context.data(), rp);  // [region.grow]
        volume_body& vb = as_volume(n);
        slot = &vb.child[space_.volume(vb.axis, rp)];
        continue;
      }
      leaf_body& leaf = as_leaf(n);
      path.pop_back();  // pushed again when the slot is re-read
      if (!leaf.lock.try_lock()) {  // [lock.acquire]
        // [stats.count] relaxed: a statistic, counted once per waiting insert.
        if (!waited) waited = true, lock_waits_.fetch_add(1, std::memory_order_relaxed);
        // [leaf.replaced] acquire: pairs with the rebuild's release; the new subtree is then
        // reachable from the root, while this leaf's slot inside the old one never changes.
        if (leaf.replaced.load(std::memory_order_acquire)) slot = &root_, path.clear();
        detail::cpu_relax();  // held by another insert, or replaced by a split: re-read the slot
        continue;
      }
      path.push_back(slot);
      // relaxed: guarded by the leaf lock; only the holder writes size.
      const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);
      if (m < LeafSize) {
        try {
          ::new (values(n) + m) T(value);
        } catch (...) {
          leaf.lock.unlock();
          throw;
        }
        std::copy(flat, flat + layout_.dim, key(n, m));
        space_.region_grow(region(n), n->context.data(), rp);  // [region.grow], guarded by lock
        // [leaf.publish] release: makes values(n)[m], its key and the regions grown above visible
        // to any reader that acquires size >= m + 1; pairs with [leaf.read].
        leaf.size.store(m + 1, std::memory_order_release);  // LINEARIZES insert (case 1)
        leaf.lock.unlock();  // [lock.release]
        return;
      }
      node* replacement;
      try {
        replacement = split(n);  // a branch, or a compacted leaf if values were erased
      } catch (...) {
        leaf.lock.unlock();
        throw;
      }
      // [branch.publish] release: the new subtree (nodes, regions, copied values) is complete
      // before any reader or inserter can load it; pairs with [child.read].
      slot->store(replacement, std::memory_order_release);  // LINEARIZES the split (case 2)
      path.pop_back();
      // The old leaf stays locked forever: waiters re-read the slot and follow the new branch.
      // Readers may still be inside it, so under concurrent it is retired, freed once they left.
      if constexpr (traits::concurrent_readers)
        reclaimer_.retire(n, &free_retired, this);
      else
        free_node(n);
      // loop: the next iteration loads the replacement and descends into it
    }
  }

  /// Child of a binary branch for a key: by its coordinate, ties (coordinate == split) to a
  /// random side so that equal keys spread over both children instead of piling into one.
  std::size_t follow(const branch_body& b, const scalar* rp) const noexcept {
    const scalar c = space_.coordinate(b.axis, rp);
    if (c < b.split) return 0;
    if (c > b.split) return 1;
    return tie_bit();
  }
  static std::size_t tie_bit() noexcept {
    thread_local std::uint64_t state = 0x9e3779b97f4a7c15ull ^ reinterpret_cast<std::uintptr_t>(&state);
    state ^= state << 13, state ^= state >> 7, state ^= state << 17;  // xorshift64
    return static_cast<std::size_t>(state >> 63);
  }

  /// Builds the node that replaces full leaf n (Algorithm 3): a branch or volume node over two or
  /// four new leaves or, when some of n's values were erased, one compacted leaf. n is locked, so
  /// its values, erase marks and region do not change; nothing built here is shared until the
  /// caller publishes it.
  node* split(node* n) const {
    std::array<std::uint32_t, LeafSize> live;
    std::size_t m = 0;
    for (std::uint32_t i = 0; i < LeafSize; ++i)
      if (!as_leaf(n).erased[i].load(std::memory_order_relaxed)) live[m++] = i;  // guarded by lock
    detail::scratch<scalar> rps(LeafSize * layout_.rp);
    auto rp_of = [&](std::size_t i) { return rps.data() + i * layout_.rp; };
    for (std::size_t r = 0; r < m; ++r) space_.to_region_point(key(n, live[r]), rp_of(live[r]));

    std::vector<node*> made;  // freed if a copy or an allocation throws
    auto leaf_in = [&](const context_t& ctx) {
      made.push_back(nullptr);  // reserve first, so that push_back cannot throw after make_leaf
      return made.back() = make_leaf(ctx);
    };
    try {
      if (m < LeafSize) {  // compaction: drop the erased values, keep the rest in one leaf
        node* fresh = leaf_in(n->context);
        for (std::size_t r = 0; r < m; ++r) append(fresh, n, live[r], rp_of(live[r]));
        return fresh;
      }
      const split_candidate<scalar> cand = space_.best_split(region(n), n->context.data());
      const std::size_t axis = cand.axis;
      if (space_.kind_of(axis) == split_kind::volume) {
        made.push_back(nullptr);
        node* b = made.back() = make_node(node_kind::volume, layout_.volume_bytes, n->context);
        volume_body& vb = *::new (&as_volume(b)) volume_body{};
        vb.axis = static_cast<std::uint32_t>(axis);
        copy_region(n, b);
        node* kids[4];
        for (int v = 0; v < 4; ++v) {
          context_t ctx = n->context;
          space_.enter_volume(ctx.data(), axis, v);
          kids[v] = leaf_in(ctx);
          vb.child[v].store(kids[v], std::memory_order_relaxed);  // b not yet shared
        }
        for (std::size_t i = 0; i < LeafSize; ++i) append(kids[space_.volume(axis, rp_of(i))], n, i, rp_of(i));
        return b;
      }
      // Median split: the lower half of the coordinates left, the upper half right.
      std::array<std::pair<scalar, std::uint32_t>, LeafSize> order;
      for (std::uint32_t i = 0; i < LeafSize; ++i) order[i] = {space_.coordinate(axis, rp_of(i)), i};
      constexpr std::size_t half = LeafSize / 2;
      std::nth_element(order.begin(), order.begin() + half, order.end());
      const scalar hi = order[half].first;
      const scalar lo = std::max_element(order.begin(), order.begin() + half)->first;
      made.push_back(nullptr);
      node* b = made.back() = make_node(node_kind::branch, layout_.branch_bytes, n->context);
      branch_body& bb = *::new (&as_branch(b)) branch_body{};
      bb.axis = static_cast<std::uint32_t>(axis);
      bb.split = std::clamp(lo + (hi - lo) / 2, lo, hi);  // midway, never outside [lo, hi]
      copy_region(n, b);
      node* kids[2] = {leaf_in(n->context), leaf_in(n->context)};
      for (int c = 0; c < 2; ++c) bb.child[c].store(kids[c], std::memory_order_relaxed);  // not shared
      for (std::size_t r = 0; r < LeafSize; ++r) {
        const std::uint32_t i = order[r].second;
        append(kids[r < half ? 0 : 1], n, i, rp_of(i));
      }
      return b;
    } catch (...) {
      for (auto it = made.rbegin(); it != made.rend(); ++it)
        if (*it) free_node(*it);
      throw;
    }
  }
  /// Appends value i of leaf `from` to the unshared leaf `to`.
  void append(node* to, const node* from, std::size_t i, const scalar* rp) const {
    leaf_body& leaf = as_leaf(to);
    const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);  // `to` is not shared yet
    ::new (values(to) + m) T(values(from)[i]);
    std::copy(key(from, i), key(from, i) + layout_.dim, key(to, m));
    space_.region_grow(region(to), to->context.data(), rp);
    leaf.size.store(m + 1, std::memory_order_relaxed);  // published by [branch.publish]
  }

  // ---- rebalancing (sorted and other adversarial insert orders) --------------------------------
  // Median splits of full leaves keep a tree balanced for random insert orders, but keys that
  // arrive sorted all go to the last leaf, so every split adds a level: the depth grows linearly.
  // An insert that lands deeper than depth_limit(n) rebuilds, scapegoat-style, the lowest ancestor
  // subtree that is itself too deep for its size and whose rebuilt height brings the leaf within
  // the limit. Rebuilding locks every leaf of the subtree (waiting only for inserts that hold one),
  // builds a balanced copy, publishes it with one release store ([rebuild.publish]) and retires
  // the old nodes; queries never wait and read the old or the new subtree, which hold the same
  // values. One rebuild at a time (try-lock; a deep insert that finds one running skips).

  static std::vector<child_ptr*>& path_buffer() {
    thread_local std::vector<child_ptr*> path;  // reused: no allocation per insert
    return path;
  }
  static std::size_t log2_ceil(std::size_t x) noexcept { return static_cast<std::size_t>(std::bit_width(x)); }
  /// Depth (slots from the root) an insert may reach before it triggers a rebuild.
  static std::size_t depth_limit(std::size_t n) noexcept { return 2 * log2_ceil(n / LeafSize + 1) + 6; }
  /// Values that a rebuilt leaf receives: room is left for later inserts.
  static constexpr std::size_t rebuilt_fill = std::max<std::size_t>(1, LeafSize * 3 / 4);

  /// Live values below n (a heuristic while inserts run).
  std::size_t count_below(const node* n) const noexcept {
    if (n->kind == node_kind::leaf) return live_count(n);
    std::size_t total = 0;
    for (const node* c : children(n))
      if (c) total += count_below(c);
    return total;
  }
  /// The child slots of a branch or volume node.
  std::array<child_ptr*, 4> child_slots(const node* n) const noexcept {
    std::array<child_ptr*, 4> out{};
    if (n->kind == node_kind::branch)
      for (std::size_t c = 0; c < 2; ++c) out[c] = &as_branch(n).child[c];
    else if (n->kind == node_kind::volume)
      for (std::size_t c = 0; c < 4; ++c) out[c] = &as_volume(n).child[c];
    return out;
  }

  void rebalance(const std::vector<child_ptr*>& path) {
    std::unique_lock one_rebuild(rebuild_lock_, std::try_to_lock);
    if (!one_rebuild.owns_lock()) return;
    // The path is still linked iff each slot lies in the node its predecessor holds (only rebuilds
    // replace branches, and they are serialised by rebuild_lock_). The nodes are not freed: this
    // insert's read guard is still held.
    std::vector<const node*> nodes(path.size());
    for (std::size_t i = 0; i < path.size(); ++i) {
      nodes[i] = path[i]->load(std::memory_order_acquire);  // [child.read]
      if (i + 1 < path.size()) {
        const auto slots = child_slots(nodes[i]);
        if (std::find(slots.begin(), slots.end(), path[i + 1]) == slots.end()) return;
      }
    }
    const std::size_t limit = depth_limit(size());
    std::size_t total = count_below(nodes.back());
    for (std::size_t i = path.size() - 1; i-- > 0;) {
      for (child_ptr* c : child_slots(nodes[i]))
        if (c && c != path[i + 1]) total += count_below(c->load(std::memory_order_acquire));
      const std::size_t height = path.size() - 1 - i;
      const std::size_t balanced = log2_ceil(total / rebuilt_fill + 1) + 1;
      if (height > 2 * balanced && i + balanced <= limit) {
        rebuild(*path[i], nodes[i]->context);
        return;
      }
    }
  }

  /// Replaces the subtree in slot by a balanced one holding the same live values.
  void rebuild(child_ptr& slot, const context_t& ctx) {
    std::vector<node*> old_leaves, old_branches;
    lock_leaves(slot, old_leaves, old_branches);
    // Every leaf is locked: no insert or erase can change the values below slot now.
    std::vector<const node*> from;
    std::vector<std::uint32_t> index;
    for (node* leaf : old_leaves) {
      const std::uint32_t m = as_leaf(leaf).size.load(std::memory_order_relaxed);  // guarded by its lock
      for (std::uint32_t i = 0; i < m; ++i)
        if (!erased(leaf, i)) from.push_back(leaf), index.push_back(i);
    }
    node* fresh = nullptr;
    std::vector<node*> made;
    try {
      std::vector<scalar> rps(from.size() * layout_.rp);
      for (std::size_t e = 0; e < from.size(); ++e)
        space_.to_region_point(key(from[e], index[e]), rps.data() + e * layout_.rp);
      std::vector<std::uint32_t> order(from.size());
      for (std::uint32_t e = 0; e < order.size(); ++e) order[e] = e;
      const build_input in{from, index, rps};
      fresh = build(in, order.data(), order.data() + order.size(), ctx, made);
    } catch (...) {  // out of memory or a throwing copy: keep the old subtree, which is intact
      for (node* n : made)
        if (n) free_node(n);  // null: reserved, allocation failed
      for (node* leaf : old_leaves) as_leaf(leaf).lock.unlock();
      return;
    }
    // [rebuild.publish] release: the balanced subtree is complete; pairs with [child.read]. It
    // holds exactly the old subtree's live values, so no insert or erase linearizes here.
    slot.store(fresh, std::memory_order_release);
    rebuilds_.fetch_add(1, std::memory_order_relaxed);  // [stats.count]
    for (node* leaf : old_leaves) {
      // [leaf.replaced] release: a writer that acquires true restarts from the root and then
      // loads the new subtree (the store above is sequenced before this one).
      as_leaf(leaf).replaced.store(true, std::memory_order_release);
    }
    for (auto* list : {&old_leaves, &old_branches})
      for (node* n : *list) {
        if constexpr (traits::concurrent_readers) reclaimer_.retire(n, &free_retired, this);
        else free_node(n);
      }
  }

  /// Locks every leaf below slot, following splits that publish while it walks.
  void lock_leaves(child_ptr& slot, std::vector<node*>& leaves, std::vector<node*>& branches) {
    for (;;) {
      node* n = slot.load(std::memory_order_acquire);  // [child.read]
      if (n->kind != node_kind::leaf) {
        branches.push_back(n);
        for (child_ptr* c : child_slots(n))
          if (c) lock_leaves(*c, leaves, branches);
        return;
      }
      if (as_leaf(n).lock.try_lock()) {  // [lock.acquire]; a leaf this finds locked forever has
        leaves.push_back(n);             // been split, and the slot shows the new branch
        return;
      }
      detail::cpu_relax();
    }
  }

  struct build_input {
    const std::vector<const node*>& leaf;      // entry e: slot index[e] of leaf[e]
    const std::vector<std::uint32_t>& index;
    const std::vector<scalar>& rps;            // entry e's region point at e * layout_.rp
  };
  /// A balanced subtree over entries [b, e) in context ctx; every node made is added to `made`.
  node* build(const build_input& in, std::uint32_t* b, std::uint32_t* e, const context_t& ctx,
              std::vector<node*>& made) const {
    const std::size_t m = static_cast<std::size_t>(e - b);
    auto rp = [&](std::uint32_t entry) { return in.rps.data() + std::size_t{entry} * layout_.rp; };
    if (m <= rebuilt_fill) {
      made.push_back(nullptr);
      node* leaf = made.back() = make_leaf(ctx);
      for (std::uint32_t* it = b; it != e; ++it) append(leaf, in.leaf[*it], in.index[*it], rp(*it));
      return leaf;
    }
    made.push_back(nullptr);
    const auto cells = std::make_unique<cell<scalar>[]>(layout_.region_cells);
    context_t scratch = ctx;
    space_.region_clear(cells.get(), scratch.data());
    for (std::uint32_t* it = b; it != e; ++it) space_.region_grow(cells.get(), ctx.data(), rp(*it));
    const std::size_t axis = space_.best_split(cells.get(), ctx.data()).axis;
    node* n;
    if (space_.kind_of(axis) == split_kind::volume) {
      n = made.back() = make_node(node_kind::volume, layout_.volume_bytes, ctx);
      volume_body& vb = *::new (&as_volume(n)) volume_body{};
      vb.axis = static_cast<std::uint32_t>(axis);
      std::uint32_t* cut = b;
      for (int v = 0; v < 4; ++v) {
        std::uint32_t* next = std::partition(cut, e, [&](std::uint32_t x) { return space_.volume(axis, rp(x)) == v; });
        context_t child_ctx = ctx;
        space_.enter_volume(child_ctx.data(), axis, v);
        vb.child[static_cast<std::size_t>(v)].store(build(in, cut, next, child_ctx, made), std::memory_order_relaxed);
        cut = next;  // not shared until [rebuild.publish]
      }
    } else {
      std::uint32_t* mid = b + m / 2;
      auto coord = [&](std::uint32_t x) { return space_.coordinate(axis, rp(x)); };
      std::nth_element(b, mid, e, [&](std::uint32_t x, std::uint32_t y) { return coord(x) < coord(y); });
      const scalar hi = coord(*mid);
      scalar lo = coord(*b);
      for (std::uint32_t* it = b; it != mid; ++it) lo = std::max(lo, coord(*it));
      n = made.back() = make_node(node_kind::branch, layout_.branch_bytes, ctx);
      branch_body& bb = *::new (&as_branch(n)) branch_body{};
      bb.axis = static_cast<std::uint32_t>(axis);
      bb.split = std::clamp(lo + (hi - lo) / 2, lo, hi);
      bb.child[0].store(build(in, b, mid, ctx, made), std::memory_order_relaxed);  // not shared yet
      bb.child[1].store(build(in, mid, e, ctx, made), std::memory_order_relaxed);
    }
    for (std::uint32_t* it = b; it != e; ++it) space_.region_grow(region(n), ctx.data(), rp(*it));
    return n;
  }

  // ---- erase -----------------------------------------------------------------------------------
  static bool same_value(const T& a, const T& b) {
    if constexpr (detail::comparable<T>::value) return a == b;
    else return true;  // no operator==: the equal key decides
  }
  enum class erase_result { erased, absent, retry };

  /// Erases one live slot equal to (q, value) below the node in slot. Visits only nodes whose
  /// region may hold q (bound 0).
  erase_result erase_below(child_ptr& slot, const scalar* q, const T& value) {
    node* n = slot.load(std::memory_order_acquire);  // [child.read]
    if (!(bound(n, q) <= 0)) return erase_result::absent;
    if (n->kind == node_kind::branch || n->kind == node_kind::volume) {
      const int count = n->kind == node_kind::branch ? 2 : 4;
      for (int c = 0; c < count; ++c) {
        child_ptr& child = n->kind == node_kind::branch ? as_branch(n).child[c] : as_volume(n).child[c];
        const erase_result r = erase_below(child, q, value);
        if (r != erase_result::absent) return r;
      }
      return erase_result::absent;
    }
    auto match = [&](std::uint32_t m) -> std::uint32_t {
      for (std::uint32_t i = 0; i < m; ++i)
        if (!erased(n, i) && std::equal(q, q + layout_.dim, key(n, i)) && same_value(values(n)[i], value))
          return i;
      return m;
    };
    leaf_body& leaf = as_leaf(n);
    std::uint32_t m = leaf.size.load(std::memory_order_acquire);  // [leaf.read]
    if (match(m) == m) return erase_result::absent;
    // Lock the leaf so that no split copies it while a slot is marked. A replaced leaf stays
    // locked forever; the slot then no longer holds it, and the caller descends again.
    while (!leaf.lock.try_lock()) {  // [lock.acquire]
      if (slot.load(std::memory_order_acquire) != n ||     // [child.read]: split
          leaf.replaced.load(std::memory_order_acquire))  // [leaf.replaced]: rebuilt
        return erase_result::retry;
      detail::cpu_relax();
    }
    m = leaf.size.load(std::memory_order_relaxed);  // guarded by the lock
    const std::uint32_t i = match(m);               // again: another erase may have taken it
    if (i < m) {
      // [erase.mark] relaxed: queries that happen after this erase returns see it by coherence;
      // the next lock holder (a split or another erase) sees it through [lock.release].
      leaf.erased[i].store(true, std::memory_order_relaxed);  // LINEARIZES erase
    }
    leaf.lock.unlock();  // [lock.release]
    return i < m ? erase_result::erased : erase_result::absent;
  }

  // ---- queries (Algorithm 4) -------------------------------------------------------------------
  /// Whether slot i of leaf n was erased.
  bool erased(const node* n, std::uint32_t i) const noexcept {
    // [erase.read] relaxed: an erase that happened before this query set the flag before that,
    // so coherence makes this load see it; a concurrent erase may or may not be seen.
    return as_leaf(n).erased[i].load(std::memory_order_relaxed);
  }
  std::size_t live_count(const node* n) const noexcept {
    const std::uint32_t m = as_leaf(n).size.load(std::memory_order_acquire);  // [leaf.read]
    std::size_t live = 0;
    for (std::uint32_t i = 0; i < m; ++i) live += erased(n, i) ? 0 : 1;
    return live;
  }

  scalar bound(const node* n, const scalar* q) const noexcept {
    // [region.read] relaxed: a region only grows, and every growth that a value's insert made is
    // ordered before that value's [leaf.publish]. So for every value this query can have
    // synchronised with, the region read here already contains it; values it has not synchronised
    // with are concurrent inserts, which the query may or may not see.
    return space_.region_rbound(region(n), n->context.data(), q);
  }

  template <class Set>
  void search(const scalar* q, Set& set) const {
    const node* root = root_.load(std::memory_order_acquire);  // [child.read]
    const scalar b = bound(root, q);
    if (set.admits(b)) visit(root, q, set);
  }

  template <class Set>
  void visit(const node* n, const scalar* q, Set& set) const {
    switch (n->kind) {
      case node_kind::leaf: {
        // [leaf.read] acquire: pairs with [leaf.publish]; slots below m are complete.
        const std::uint32_t m = as_leaf(n).size.load(std::memory_order_acquire);
        const scalar* k = keys(n);
        const T* v = values(n);
        for (std::uint32_t i = 0; i < m; ++i, k += layout_.dim)
          if (!erased(n, i)) set.offer(space_.rdistance(q, k), v[i]);
        return;
      }
      case node_kind::branch: {
        const branch_body& bb = as_branch(n);
        // [child.read] acquire: pairs with [branch.publish].
        const node* c0 = bb.child[0].load(std::memory_order_acquire);
        const node* c1 = bb.child[1].load(std::memory_order_acquire);
        scalar b0 = bound(c0, q), b1 = bound(c1, q);
        if (b1 < b0) std::swap(c0, c1), std::swap(b0, b1);  // nearer child first
        if (set.admits(b0)) visit(c0, q, set);
        if (set.admits(b1)) visit(c1, q, set);  // re-checked: the first child may have tightened
        return;
      }
      case node_kind::volume: {
        const volume_body& vb = as_volume(n);
        std::array<std::pair<scalar, const node*>, 4> kids;
        for (std::size_t v = 0; v < 4; ++v) {
          const node* c = vb.child[v].load(std::memory_order_acquire);  // [child.read]
          kids[v] = {bound(c, q), c};
        }
        std::sort(kids.begin(), kids.end(),
                  [](const auto& a, const auto& b) { return a.first < b.first; });
        for (const auto& [b, c] : kids)
          if (set.admits(b)) visit(c, q, set);
        return;
      }
    }
  }

  template <class F>
  void walk(const node* n, F& f) const {
    if (n->kind == node_kind::leaf) {
      const std::uint32_t m = as_leaf(n).size.load(std::memory_order_acquire);  // [leaf.read]
      for (std::uint32_t i = 0; i < m; ++i)
        if (!erased(n, i)) f(std::as_const(values(n)[i]));
      return;
    }
    for (const node* c : children(n))
      if (c) walk(c, f);
  }

  /// The children of a branch or volume node ([child.read] acquire loads); null-padded.
  std::array<const node*, 4> children(const node* n) const noexcept {
    std::array<const node*, 4> out{};
    if (n->kind == node_kind::branch)
      for (std::size_t c = 0; c < 2; ++c) out[c] = as_branch(n).child[c].load(std::memory_order_acquire);
    else if (n->kind == node_kind::volume)
      for (std::size_t c = 0; c < 4; ++c) out[c] = as_volume(n).child[c].load(std::memory_order_acquire);
    return out;
  }

  // ---- introspection ---------------------------------------------------------------------------
  void stats_of(const node* n, std::size_t depth, tree_stats& s) const {
    if (!n) return;
    s.depth = std::max(s.depth, depth);
    if (n->kind == node_kind::leaf) {
      ++s.leaves;
      s.values += live_count(n);
      s.bytes += layout_.leaf_bytes;
      return;
    }
    ++s.branches;
    s.bytes += n->kind == node_kind::branch ? layout_.branch_bytes : layout_.volume_bytes;
    for (const node* c : children(n)) stats_of(c, depth + 1, s);
  }

  [[noreturn]] static void fail(const std::string& what) {
    throw std::logic_error("cknn::kd_tree::verify: " + what);
  }
  void verify_node(const node* n, std::vector<const node*>& path, std::size_t& count) const {
    path.push_back(n);
    if (n->kind == node_kind::leaf) {
      const std::uint32_t m = as_leaf(n).size.load(std::memory_order_acquire);
      if (m > LeafSize) fail("leaf holds " + std::to_string(m) + " values, more than LeafSize");
      detail::scratch<scalar> rp(layout_.rp);
      for (std::uint32_t i = 0; i < m; ++i) {
        if (erased(n, i)) continue;
        space_.to_region_point(key(n, i), rp.data());
        for (std::size_t d = 0; d < path.size(); ++d) {
          const node* a = path[d];
          if (!space_.region_contains(region(a), a->context.data(), rp.data()))
            fail("a key lies outside the region of its ancestor at depth " + std::to_string(d));
          if (d + 1 == path.size()) break;
          const node* below = path[d + 1];
          if (a->kind == node_kind::branch) {
            const branch_body& bb = as_branch(a);
            const scalar c = space_.coordinate(bb.axis, rp.data());
            const bool left = bb.child[0].load(std::memory_order_acquire) == below;
            if (left ? !(c <= bb.split) : !(c >= bb.split))
              fail("a key lies on the wrong side of the split at depth " + std::to_string(d));
          } else if (a->kind == node_kind::volume) {
            const volume_body& vb = as_volume(a);
            const int v = space_.volume(vb.axis, rp.data());
            if (vb.child[v].load(std::memory_order_acquire) != below)
              fail("a key lies below the wrong SO(3) volume at depth " + std::to_string(d));
          }
        }
      }
      count += live_count(n);
    } else {
      for (const node* c : children(n))
        if (c) verify_node(c, path, count);
    }
    path.pop_back();
  }

  static void free_retired(void* p, const void* tree) {
    static_cast<const kd_tree*>(tree)->free_node(static_cast<node*>(p));
  }

  Space space_;
  [[no_unique_address]] KeyOf key_of_;
  layout_t layout_;
  context_t root_context_;
  child_ptr root_;  // [child.read]/[branch.publish], as a branch's child slot
  alignas(detail::cache_line) cell<std::size_t> size_{0};  // [size.count]
  mutable typename traits::structure_lock structure_lock_;
  detail::spin_lock rebuild_lock_;  // one rebuild at a time (see rebalance)
  cell<std::size_t> lock_waits_{0}, rebuilds_{0};  // [stats.count]: statistics for stats()
  // Frees replaced leaves once no reader can hold them (concurrent only; a no-op otherwise).
  mutable std::conditional_t<traits::concurrent_readers, detail::reclaimer, detail::no_reclaimer> reclaimer_;
  using read_guard = typename decltype(reclaimer_)::guard;
};

}  // namespace cknn
