#pragma once
// cknn/kd_tree.hpp -- the concurrent batched kd-tree (the paper's Algorithms 1-4).
//
// A kd-tree whose leaves batch up to LeafSize values and split at the median of the axis of
// largest weighted extent when full; SO(3) axes split first into four volumes, then by planes
// through the origin. Every subtree has the tight region of the keys below it, grown by inserts
// and kept in the *link* that points to it (so a query bounds both children of a branch from the
// branch itself, one cache line, without touching them), and queries prune a subtree when the
// region's lower bound cannot beat the results so far.
//
// Thread contract (Policy = concurrent, the default):
//   - insert, erase, nearest, within, for_each, size and empty may all overlap, from any threads.
//   - Queries are wait-free: no lock, no retry loop; entering and leaving the reclamation phase
//     (detail/reclaim.hpp) is a fixed handful of atomic operations. An insert or erase waits
//     while another writer holds the leaf it needs (a per-leaf spin lock; rare, paper Lemma 4),
//     while a rebuild of a too-deep subtree (sorted input) holds that subtree's leaves, and (an
//     insert whose split retires a leaf) while another thread holds the reclaimer's lock; the
//     insert that lands too deep performs the rebuild itself.
//   - Visibility: once insert(v) has returned in thread A, every query that happens after that
//     return (e.g. after A published it with a release store that B acquired) can find v; a value
//     a query has found, every later query of the same thread finds (Lemma 3). A query never
//     returns a value that was not inserted, and every distance it returns is exact.
//   - size() counts completed inserts minus completed erases; during concurrent inserts it may
//     briefly lag what queries can already see.
//   - clear(), assignment and destruction are never thread-safe.
//   - Memory: a leaf replaced by a split is retired, not freed at once, because readers may still
//     be inside it; it is freed once every operation that could have reached it has finished
//     (detail/reclaim.hpp), so memory stays within a few hundred leaves of the single-thread tree
//     while operations come and go. One that stays inside the tree (a preempted query, a slow
//     for_each callback) holds back the freeing of every node retired after it entered, until it
//     returns (docs/concurrency.md, section 4).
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
      : space_(std::move(space)), key_of_(std::move(key_of)), layout_(space_) {
    root_ = make_root_link();  // before any sharing
  }
  kd_tree(const kd_tree&) = delete;
  kd_tree& operator=(const kd_tree&) = delete;
  ~kd_tree() {
    reclaimer_.drain();
    free_subtree(root_->child.load(std::memory_order_relaxed));  // teardown: not shared
    free_link_block(root_);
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
    std::vector<link*>& path = path_buffer();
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
      const erase_result r = erase_below(*root_, q.data(), value);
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
    walk(root_->child.load(std::memory_order_acquire), f);  // [child.read]
  }

  /// Removes every value. Never thread-safe. Throws: std::bad_alloc (the tree is then empty).
  void clear() {
    link* fresh = make_root_link();
    reclaimer_.drain();
    free_subtree(root_->child.load(std::memory_order_relaxed));  // not shared: no order needed
    free_link_block(root_);
    root_ = fresh;
    size_.store(0, std::memory_order_relaxed);  // [size.count]; clear is never concurrent
  }

  /// Shape and memory of the tree. Not to be called beside inserts.
  tree_stats stats() const {
    tree_stats s;
    stats_of(root_->child.load(std::memory_order_acquire), 1, s);  // [child.read]; stats runs quiescent
    s.retired_leaves = reclaimer_.pending();
    s.lock_waits = lock_waits_.load(std::memory_order_relaxed);  // [stats.count]
    s.rebuilds = rebuilds_.load(std::memory_order_relaxed);  // [stats.count]
    s.bytes += s.retired_leaves * layout_.leaf_bytes;
    if (s.leaves) s.mean_leaf_fill = double(s.values) / double(s.leaves * LeafSize);
    return s;
  }

  /// Checks the tree's invariants: every region holds the keys below it, every key lies on its
  /// side of every split above it, every key below volume child v lies in volume v, leaves are
  /// within capacity and the values number size(). Not to be called beside inserts.
  /// Throws: std::logic_error describing the first violation.
  void verify() const {
    std::vector<const link*> path;
    std::size_t count = 0;
    verify_below(root_, path, count);
    if (count != size())
      throw std::logic_error("cknn::kd_tree::verify: " + std::to_string(count) +
                             " values reachable, size() is " + std::to_string(size()));
  }

 private:
  // ---- nodes and links -------------------------------------------------------------------------
  // A *link* is where a subtree hangs: its child pointer, the SO(3) context of its region and the
  // region's cells. The root link is a block of its own; a branch holds two links, a volume node
  // four, in one allocation with the branch: header | body | links. A leaf is header | body |
  // keys | values. Sizes depend on the space's run-time dimensions, so offsets live in `layout_`.
  enum class node_kind : std::uint8_t { leaf, branch, volume };
  static constexpr std::size_t context_bytes = std::max<std::size_t>(1, Space::context_size);
  using context_t = std::array<std::int8_t, context_bytes>;

  struct node {
    node_kind kind;  // immutable
  };
  using child_ptr = cell<node*>;
  struct link {
    // [child.read]/[branch.publish]: replaced (leaf -> branch, or subtree -> rebuilt subtree) by a
    // release store and read with acquire, so a reader that sees a node sees it fully built.
    child_ptr child;
    context_t context;  // immutable: the SO(3) volumes the region below lies in
    // followed by the region's cells ([region.grow] / [region.read])
  };
  struct branch_body {
    scalar split;        // immutable: link 0's keys have coordinate <= split, link 1's >= split
    std::uint32_t axis;  // immutable
  };
  struct volume_body {
    std::uint32_t axis;  // immutable; link v holds the keys of SO(3) volume v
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
    std::size_t link_region_off, link_bytes, body_off, links_off, keys_off, values_off;
    std::size_t leaf_bytes, branch_bytes, volume_bytes;
    static constexpr std::size_t align =
        std::max({alignof(node), alignof(link), alignof(cell<scalar>), alignof(branch_body),
                  alignof(volume_body), alignof(leaf_body), alignof(T), alignof(scalar)});
    explicit layout_t(const Space& s)
        : dim(s.dimension()), rp(s.region_point_size()), region_cells(s.region_size()) {
      link_region_off = align_up(sizeof(link), alignof(cell<scalar>));
      link_bytes = align_up(link_region_off + region_cells * sizeof(cell<scalar>), alignof(link));
      body_off = align_up(sizeof(node), std::max({alignof(branch_body), alignof(volume_body), alignof(leaf_body)}));
      links_off = align_up(body_off + std::max(sizeof(branch_body), sizeof(volume_body)), alignof(link));
      keys_off = align_up(body_off + sizeof(leaf_body), alignof(scalar));
      values_off = align_up(keys_off + LeafSize * dim * sizeof(scalar), alignof(T));
      leaf_bytes = align_up(values_off + LeafSize * sizeof(T), align);
      branch_bytes = align_up(links_off + 2 * link_bytes, align);
      volume_bytes = align_up(links_off + 4 * link_bytes, align);
    }
  };

  template <class X>
  static X* at(const void* p, std::size_t off) noexcept {
    return std::launder(reinterpret_cast<X*>(static_cast<char*>(const_cast<void*>(p)) + off));
  }
  cell<scalar>* region(const link* l) const noexcept { return at<cell<scalar>>(l, layout_.link_region_off); }
  link* link_of(const node* n, std::size_t i) const noexcept {
    return at<link>(n, layout_.links_off + i * layout_.link_bytes);
  }
  static std::size_t arity(const node* n) noexcept {
    return n->kind == node_kind::branch ? 2 : n->kind == node_kind::volume ? 4 : 0;
  }
  branch_body& as_branch(const node* n) const noexcept { return *at<branch_body>(n, layout_.body_off); }
  volume_body& as_volume(const node* n) const noexcept { return *at<volume_body>(n, layout_.body_off); }
  leaf_body& as_leaf(const node* n) const noexcept { return *at<leaf_body>(n, layout_.body_off); }
  scalar* keys(const node* n) const noexcept { return at<scalar>(n, layout_.keys_off); }
  T* values(const node* n) const noexcept { return at<T>(n, layout_.values_off); }
  scalar* key(const node* leaf, std::size_t i) const noexcept { return keys(leaf) + i * layout_.dim; }

  static void* allocate(std::size_t bytes) { return ::operator new(bytes, std::align_val_t{layout_t::align}); }
  // Unsized: clang does not declare sized deallocation unless -fsized-deallocation is given.
  static void deallocate(void* p) noexcept { ::operator delete(p, std::align_val_t{layout_t::align}); }

  /// Constructs an unshared link at mem: child, context, empty region.
  link* make_link(void* mem, const context_t& ctx, node* child) const noexcept {
    link* l = ::new (mem) link{};
    l->context = ctx;
    l->child.store(child, std::memory_order_relaxed);  // not shared yet
    cell<scalar>* r = region(l);
    for (std::size_t i = 0; i < layout_.region_cells; ++i) ::new (r + i) cell<scalar>();
    context_t discarded = ctx;  // region_clear also resets a context; the link keeps its own
    space_.region_clear(r, discarded.data());
    return l;
  }
  /// The root link over an empty leaf, in no SO(3) volume (the context region_clear writes).
  link* make_root_link() const {
    void* mem = allocate(layout_.link_bytes);
    context_t ctx{};
    {
      const auto cells = std::make_unique<cell<scalar>[]>(layout_.region_cells);
      space_.region_clear(cells.get(), ctx.data());
    }
    node* leaf = nullptr;
    try {
      leaf = make_leaf();
    } catch (...) {
      deallocate(mem);
      throw;
    }
    return make_link(mem, ctx, leaf);
  }
  static void free_link_block(link* l) noexcept { deallocate(l); }

  node* make_leaf() const {
    node* n = ::new (allocate(layout_.leaf_bytes)) node{node_kind::leaf};
    ::new (&as_leaf(n)) leaf_body{};
    return n;
  }
  /// A binary branch whose two links lie in context ctx and hold no children yet.
  node* make_branch(std::size_t axis, scalar split_value, const context_t& ctx) const {
    node* n = ::new (allocate(layout_.branch_bytes)) node{node_kind::branch};
    ::new (&as_branch(n)) branch_body{split_value, static_cast<std::uint32_t>(axis)};
    for (std::size_t c = 0; c < 2; ++c)
      make_link(at<char>(n, layout_.links_off + c * layout_.link_bytes), ctx, nullptr);
    return n;
  }
  /// A volume node splitting SO(3) axis `axis`; link v lies in ctx with volume v entered.
  node* make_volume(std::size_t axis, const context_t& ctx) const {
    node* n = ::new (allocate(layout_.volume_bytes)) node{node_kind::volume};
    ::new (&as_volume(n)) volume_body{static_cast<std::uint32_t>(axis)};
    for (std::size_t v = 0; v < 4; ++v) {
      context_t inner = ctx;
      space_.enter_volume(inner.data(), axis, static_cast<int>(v));
      make_link(at<char>(n, layout_.links_off + v * layout_.link_bytes), inner, nullptr);
    }
    return n;
  }

  void free_node(node* n) const noexcept {
    if (n->kind == node_kind::leaf) {
      const std::uint32_t m = as_leaf(n).size.load(std::memory_order_relaxed);  // not shared now
      for (std::uint32_t i = 0; i < m; ++i) values(n)[i].~T();
    }
    deallocate(n);
  }
  void free_subtree(node* n) const noexcept {
    if (!n) return;
    for (std::size_t c = 0; c < arity(n); ++c) free_subtree(link_of(n, c)->child.load(std::memory_order_relaxed));  // teardown: not shared
    free_node(n);
  }
  static void free_retired(void* p, const void* tree) {
    static_cast<const kd_tree*>(tree)->free_node(static_cast<node*>(p));
  }
  void retire(node* n) {
    if constexpr (traits::concurrent_readers) reclaimer_.retire(n, &free_retired, this);
    else free_node(n);
  }

  /// [region.grow]: grows link l's region to hold region point rp. Relaxed CAS-min/max (see
  /// detail/sync.hpp); made visible by the [leaf.publish] or [branch.publish] that follows.
  void grow(link& l, const scalar* rp) const noexcept { space_.region_grow(region(&l), l.context.data(), rp); }

  // ---- insert (Algorithms 1-3) -----------------------------------------------------------------
  /// Algorithm 1. Leaves in `path` the links from the root to the leaf that took the value.
  void insert_encoded(const T& value, const scalar* flat, const scalar* rp, std::vector<link*>& path) {
    link* at_link = root_;
    path.clear();
    bool waited = false;
    // [region.grow] on every link of the path before the value is published below, so that any
    // reader that sees the value sees every region above it containing it.
    grow(*at_link, rp);
    for (;;) {
      // [child.read] acquire: pairs with [branch.publish]; a node read here is fully built.
      node* n = at_link->child.load(std::memory_order_acquire);
      if (n->kind != node_kind::leaf) {
        path.push_back(at_link);
        const std::size_t c = n->kind == node_kind::branch ? follow(as_branch(n), rp)
                                                           : static_cast<std::size_t>(space_.volume(as_volume(n).axis, rp));
        at_link = link_of(n, c);
        grow(*at_link, rp);  // [region.grow]
        continue;
      }
      leaf_body& leaf = as_leaf(n);
      if (!leaf.lock.try_lock()) {  // [lock.acquire]
        // [stats.count] relaxed: a statistic, counted once per waiting insert.
        if (!waited) waited = true, lock_waits_.fetch_add(1, std::memory_order_relaxed);
        // [leaf.replaced] acquire: pairs with the rebuild's release; the new subtree is then
        // reachable from the root, while this leaf's link inside the old one never changes.
        if (leaf.replaced.load(std::memory_order_acquire)) at_link = root_, path.clear();
        detail::cpu_relax();  // held by another insert, or replaced by a split: re-read the link
        continue;
      }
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
        // [leaf.publish] release: makes values(n)[m], its key and the regions grown above visible
        // to any reader that acquires size >= m + 1; pairs with [leaf.read].
        leaf.size.store(m + 1, std::memory_order_release);  // LINEARIZES insert (case 1)
        leaf.lock.unlock();  // [lock.release]
        path.push_back(at_link);
        return;
      }
      node* replacement;
      try {
        replacement = split(n, *at_link, rp);  // a branch, or a compacted leaf if values were erased
      } catch (...) {
        leaf.lock.unlock();
        throw;
      }
      // [branch.publish] release: the new subtree (nodes, links, regions, copied values) is
      // complete before any reader or inserter can load it; pairs with [child.read].
      at_link->child.store(replacement, std::memory_order_release);  // LINEARIZES the split (case 2)
      // The old leaf stays locked forever: waiters re-read the link and follow the new branch.
      // Readers may still be inside it, so under concurrent it is retired, freed once they left.
      retire(n);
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

  /// Builds the node that replaces full leaf n hanging at link `at_link` (Algorithm 3): a branch
  /// or volume node over two or four new leaves or, when some of n's values were erased, one
  /// compacted leaf. The link keeps its region, which already holds every key below. n is locked,
  /// so its values and erase marks do not change; nothing built here is shared until the caller
  /// publishes it. `incoming` is the region point of the value waiting to be inserted.
  node* split(node* n, link& at_link, const scalar* incoming) const {
    std::array<std::uint32_t, LeafSize> live;
    std::size_t m = 0;
    for (std::uint32_t i = 0; i < LeafSize; ++i)
      if (!as_leaf(n).erased[i].load(std::memory_order_relaxed)) live[m++] = i;  // guarded by lock
    detail::scratch<scalar> rps(LeafSize * layout_.rp);
    auto rp_of = [&](std::size_t i) { return rps.data() + i * layout_.rp; };
    for (std::size_t r = 0; r < m; ++r) space_.to_region_point(key(n, live[r]), rp_of(live[r]));

    if (m < LeafSize) {  // compaction: drop the erased values, keep the rest in one leaf
      node* fresh = make_leaf();
      try {
        for (std::size_t r = 0; r < m; ++r) append(fresh, nullptr, n, live[r]);
      } catch (...) {
        free_node(fresh);
        throw;
      }
      return fresh;
    }
    // relaxed loads inside best_split: the region may grow concurrently (waiting inserts grew it
    // before they waited); any snapshot only steers the choice of axis.
    const std::size_t axis = space_.best_split(region(&at_link), at_link.context.data()).axis;
    node* b = nullptr;
    try {
      if (space_.kind_of(axis) == split_kind::volume) {
        b = make_volume(axis, at_link.context);
        for (std::size_t v = 0; v < 4; ++v) link_of(b, v)->child.store(make_leaf(), std::memory_order_relaxed);
        for (std::size_t i = 0; i < LeafSize; ++i) {
          link* l = link_of(b, static_cast<std::size_t>(space_.volume(axis, rp_of(i))));
          append(l->child.load(std::memory_order_relaxed), l, n, i, rp_of(i));  // b not yet shared
        }
        return b;
      }
      std::array<std::pair<scalar, std::uint32_t>, LeafSize> order;
      for (std::uint32_t i = 0; i < LeafSize; ++i) order[i] = {space_.coordinate(axis, rp_of(i)), i};
      // A leaf filled in sorted order (coordinates monotone in slot order, the waiting value
      // continuing the run) is the frontier of a sorted insert stream: keep it whole on one side
      // and give the other side to the stream, so frozen leaves stay full. Random data meets this
      // with probability about 2 / LeafSize!, so median splits stay the rule.
      const scalar next = space_.coordinate(axis, incoming);
      bool rising = next > order[LeafSize - 1].first, falling = next < order[LeafSize - 1].first;
      for (std::size_t i = 1; i < LeafSize; ++i)
        rising = rising && order[i - 1].first <= order[i].first, falling = falling && order[i - 1].first >= order[i].first;
      std::size_t cut;  // order[0, cut) go left, the rest right
      scalar lo, hi;    // the split lies in [lo, hi]
      if (rising || falling) {
        const scalar edge = order[LeafSize - 1].first;
        cut = rising ? LeafSize : 0;
        lo = rising ? edge : next, hi = rising ? next : edge;
      } else {  // median split: the lower half of the coordinates left, the upper half right
        cut = LeafSize / 2;
        std::nth_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(cut), order.end());
        hi = order[cut].first;
        lo = std::max_element(order.begin(), order.begin() + static_cast<std::ptrdiff_t>(cut))->first;
      }
      b = make_branch(axis, std::clamp(lo + (hi - lo) / 2, lo, hi), at_link.context);  // midway
      for (std::size_t c = 0; c < 2; ++c)
        link_of(b, c)->child.store(make_leaf(), std::memory_order_relaxed);  // b not yet shared
      for (std::size_t r = 0; r < LeafSize; ++r) {
        link* l = link_of(b, r < cut ? 0 : 1);
        append(l->child.load(std::memory_order_relaxed), l, n, order[r].second, rp_of(order[r].second));
      }
      return b;
    } catch (...) {
      if (b) free_subtree(b);
      throw;
    }
  }
  /// Appends value i of leaf `from` to the unshared leaf `to`, growing the unshared link `into`
  /// (if any) with region point rp.
  void append(node* to, link* into, const node* from, std::size_t i, const scalar* rp = nullptr) const {
    leaf_body& leaf = as_leaf(to);
    const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);  // `to` is not shared yet
    ::new (values(to) + m) T(values(from)[i]);
    std::copy(key(from, i), key(from, i) + layout_.dim, key(to, m));
    if (into) grow(*into, rp);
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

  static std::vector<link*>& path_buffer() {
    thread_local std::vector<link*> path;  // reused: no allocation per insert
    return path;
  }
  static std::size_t log2_ceil(std::size_t x) noexcept { return static_cast<std::size_t>(std::bit_width(x)); }
  /// Depth (links from the root) an insert may reach before it triggers a rebuild.
  static std::size_t depth_limit(std::size_t n) noexcept { return 2 * log2_ceil(n / LeafSize + 1) + 6; }
  /// Most values a rebuilt leaf receives. Full: rebuilds come from sorted streams, whose old
  /// leaves never receive another key (3/4-full leaves measured 0.5 mean fill and 25% more time on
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

  void rebalance(const std::vector<link*>& path) {
    std::unique_lock one_rebuild(rebuild_lock_, std::try_to_lock);
    if (!one_rebuild.owns_lock()) return;
    // The path is still linked iff each link lies in the node its predecessor holds (only rebuilds
    // replace branches, and they are serialised by rebuild_lock_). The nodes are not freed: this
    // insert's read guard is still held.
    if (path.empty() || path.front() != root_) return;
    std::vector<const node*> nodes(path.size());
    for (std::size_t i = 0; i < path.size(); ++i) {
      nodes[i] = path[i]->child.load(std::memory_order_acquire);  // [child.read]
      if (i + 1 < path.size()) {
        bool linked = false;
        for (std::size_t c = 0; c < arity(nodes[i]); ++c) linked = linked || link_of(nodes[i], c) == path[i + 1];
        if (!linked) return;
      }
    }
    const std::size_t limit = depth_limit(size());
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

  /// Replaces the subtree below link l by a balanced one holding the same live values.
  void rebuild(link& l) {
    std::vector<node*> old_leaves, old_branches;
    lock_leaves(l, old_leaves, old_branches);
    // Every leaf is locked: no insert or erase can change the values below l now.
    std::vector<const node*> from;
    std::vector<std::uint32_t> index;
    node* fresh = nullptr;
    try {
      for (node* leaf : old_leaves) {
        const std::uint32_t m = as_leaf(leaf).size.load(std::memory_order_relaxed);  // guarded by its lock
        for (std::uint32_t i = 0; i < m; ++i)
          if (!erased(leaf, i)) from.push_back(leaf), index.push_back(i);
      }
      std::vector<scalar> rps(from.size() * layout_.rp);
      for (std::size_t e = 0; e < from.size(); ++e)
        space_.to_region_point(key(from[e], index[e]), rps.data() + e * layout_.rp);
      std::vector<std::uint32_t> order(from.size());
      for (std::uint32_t e = 0; e < order.size(); ++e) order[e] = e;
      const build_input in{from, index, rps};
      // l's region already holds every key below it: the new subtree's root does not grow it.
      fresh = build(in, order.data(), order.data() + order.size(), l.context, nullptr);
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
        leaves.push_back(n);             // been split, and the link shows the new branch
        return;
      }
      detail::cpu_relax();
    }
  }

  struct build_input {
    const std::vector<const node*>& leaf;  // entry e: slot index[e] of leaf[e]
    const std::vector<std::uint32_t>& index;
    const std::vector<scalar>& rps;  // entry e's region point at e * layout_.rp
  };
  /// A balanced subtree over entries [b, e) whose link lies in context ctx; grows `into` (if any)
  /// with the entries. Frees what it made if anything throws.
  node* build(const build_input& in, std::uint32_t* b, std::uint32_t* e, const context_t& ctx, link* into) const {
    const std::size_t m = static_cast<std::size_t>(e - b);
    auto rp = [&](std::uint32_t entry) { return in.rps.data() + std::size_t{entry} * layout_.rp; };
    // The entries' region, once, in plain cells (nothing here is shared): it sets `into` and
    // chooses the split.
    const auto cells = std::make_unique<detail::cell<scalar, false>[]>(layout_.region_cells);
    {
      context_t scratch = ctx;
      space_.region_clear(cells.get(), scratch.data());
    }
    for (std::uint32_t* it = b; it != e; ++it) space_.region_grow(cells.get(), ctx.data(), rp(*it));
    if (into)  // unshared until [rebuild.publish]: plain copies of the cells
      for (std::size_t c = 0; c < layout_.region_cells; ++c)
        region(into)[c].store(cells[c].load(std::memory_order_relaxed), std::memory_order_relaxed);
    if (m <= rebuilt_fill) {
      node* leaf = make_leaf();
      try {
        for (std::uint32_t* it = b; it != e; ++it) append(leaf, nullptr, in.leaf[*it], in.index[*it]);
      } catch (...) {
        free_node(leaf);
        throw;
      }
      return leaf;
    }
    const std::size_t axis = space_.best_split(cells.get(), ctx.data()).axis;
    node* n = nullptr;
    try {
      if (space_.kind_of(axis) == split_kind::volume) {
        n = make_volume(axis, ctx);
        std::uint32_t* cut = b;
        for (std::size_t v = 0; v < 4; ++v) {
          std::uint32_t* next = std::partition(
              cut, e, [&](std::uint32_t x) { return static_cast<std::size_t>(space_.volume(axis, rp(x))) == v; });
          link* l = link_of(n, v);
          l->child.store(build(in, cut, next, l->context, l), std::memory_order_relaxed);  // unshared
          cut = next;
        }
        return n;
      }
      std::uint32_t* mid = b + m / 2;
      auto coord = [&](std::uint32_t x) { return space_.coordinate(axis, rp(x)); };
      std::nth_element(b, mid, e, [&](std::uint32_t x, std::uint32_t y) { return coord(x) < coord(y); });
      const scalar hi = coord(*mid);
      scalar lo = coord(*b);
      for (std::uint32_t* it = b; it != mid; ++it) lo = std::max(lo, coord(*it));
      n = make_branch(axis, std::clamp(lo + (hi - lo) / 2, lo, hi), ctx);
      link_of(n, 0)->child.store(build(in, b, mid, ctx, link_of(n, 0)), std::memory_order_relaxed);  // unshared
      link_of(n, 1)->child.store(build(in, mid, e, ctx, link_of(n, 1)), std::memory_order_relaxed);
      return n;
    } catch (...) {
      if (n) free_subtree(n);  // children stored so far; unset links hold null
      throw;
    }
  }

  // ---- erase -----------------------------------------------------------------------------------
  static bool same_value(const T& a, const T& b) {
    if constexpr (detail::comparable<T>::value) return a == b;
    else return true;  // no operator==: the equal key decides
  }
  enum class erase_result { erased, absent, retry };

  /// Erases one live slot equal to (q, value) below link l. Visits only subtrees whose region
  /// may hold q (bound 0).
  erase_result erase_below(link& l, const scalar* q, const T& value) {
    if (!(bound(l, q) <= 0)) return erase_result::absent;
    node* n = l.child.load(std::memory_order_acquire);  // [child.read]
    if (n->kind != node_kind::leaf) {
      for (std::size_t c = 0; c < arity(n); ++c) {
        const erase_result r = erase_below(*link_of(n, c), q, value);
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
    // locked forever; the link then no longer holds it, and the caller descends again.
    while (!leaf.lock.try_lock()) {  // [lock.acquire]
      if (l.child.load(std::memory_order_acquire) != n ||  // [child.read]: split
          leaf.replaced.load(std::memory_order_acquire))   // [leaf.replaced]: rebuilt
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

  scalar bound(const link& l, const scalar* q) const noexcept {
    // [region.read] relaxed: a region only grows, and every growth that a value's insert made is
    // ordered before that value's [leaf.publish]. So for every value this query can have
    // synchronised with, the region read here already contains it; values it has not synchronised
    // with are concurrent inserts, which the query may or may not see.
    return space_.region_rbound(region(&l), l.context.data(), q);
  }

  template <class Set>
  void search(const scalar* q, Set& set) const {
    if (set.admits(bound(*root_, q))) visit(root_->child.load(std::memory_order_acquire), q, set);  // [child.read]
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
          if (!erased(n, i)) set.offer(detail::reduced_distance(space_, q, k, set.cap()), v[i]);
        return;
      }
      case node_kind::branch: {
        // Both children are bounded from the links inside this node; a child is only touched
        // when it is visited.
        const link* l0 = link_of(n, 0);
        const link* l1 = link_of(n, 1);
        scalar b0 = bound(*l0, q), b1 = bound(*l1, q);
        if (b1 < b0) std::swap(l0, l1), std::swap(b0, b1);  // nearer child first
        if (set.admits(b0)) visit(l0->child.load(std::memory_order_acquire), q, set);  // [child.read]
        // re-checked: the first child may have tightened the results
        if (set.admits(b1)) visit(l1->child.load(std::memory_order_acquire), q, set);  // [child.read]
        return;
      }
      case node_kind::volume: {
        std::array<std::pair<scalar, const link*>, 4> kids;
        for (std::size_t v = 0; v < 4; ++v) kids[v] = {bound(*link_of(n, v), q), link_of(n, v)};
        std::sort(kids.begin(), kids.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
        for (const auto& [b, l] : kids)
          if (set.admits(b)) visit(l->child.load(std::memory_order_acquire), q, set);  // [child.read]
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
    for (std::size_t c = 0; c < arity(n); ++c) walk(link_of(n, c)->child.load(std::memory_order_acquire), f);  // [child.read]
  }

  // ---- introspection ---------------------------------------------------------------------------
  void stats_of(const node* n, std::size_t depth, tree_stats& s) const {
    s.depth = std::max(s.depth, depth);
    if (n->kind == node_kind::leaf) {
      ++s.leaves;
      s.values += live_count(n);
      s.bytes += layout_.leaf_bytes;
      return;
    }
    ++s.branches;
    s.bytes += n->kind == node_kind::branch ? layout_.branch_bytes : layout_.volume_bytes;
    for (std::size_t c = 0; c < arity(n); ++c)
      stats_of(link_of(n, c)->child.load(std::memory_order_acquire), depth + 1, s);  // [child.read]
  }

  [[noreturn]] static void fail(const std::string& what) {
    throw std::logic_error("cknn::kd_tree::verify: " + what);
  }
  void verify_below(const link* l, std::vector<const link*>& path, std::size_t& count) const {
    path.push_back(l);
    const node* n = l->child.load(std::memory_order_acquire);  // [child.read]; verify runs quiescent
    if (n->kind == node_kind::leaf) {
      const std::uint32_t m = as_leaf(n).size.load(std::memory_order_acquire);  // [leaf.read]
      if (m > LeafSize) fail("leaf holds " + std::to_string(m) + " values, more than LeafSize");
      detail::scratch<scalar> rp(layout_.rp);
      for (std::uint32_t i = 0; i < m; ++i) {
        if (erased(n, i)) continue;
        space_.to_region_point(key(n, i), rp.data());
        for (std::size_t d = 0; d < path.size(); ++d) {
          const link* a = path[d];
          if (!space_.region_contains(region(a), a->context.data(), rp.data()))
            fail("a key lies outside the region of its ancestor at depth " + std::to_string(d));
          if (d + 1 == path.size()) break;
          const node* above = a->child.load(std::memory_order_acquire);  // [child.read]
          const bool first = link_of(above, 0) == path[d + 1];
          if (above->kind == node_kind::branch) {
            const scalar c = space_.coordinate(as_branch(above).axis, rp.data());
            if (first ? !(c <= as_branch(above).split) : !(c >= as_branch(above).split))
              fail("a key lies on the wrong side of the split at depth " + std::to_string(d));
          } else if (link_of(above, static_cast<std::size_t>(space_.volume(as_volume(above).axis, rp.data()))) != path[d + 1]) {
            fail("a key lies below the wrong SO(3) volume at depth " + std::to_string(d));
          }
        }
      }
      count += live_count(n);
    } else {
      for (std::size_t c = 0; c < arity(n); ++c) verify_below(link_of(n, c), path, count);
    }
    path.pop_back();
  }

  Space space_;
  [[no_unique_address]] KeyOf key_of_;
  layout_t layout_;
  link* root_;  // the root link (owned); its child is the root node
  alignas(detail::cache_line) cell<std::size_t> size_{0};  // [size.count]
  mutable typename traits::structure_lock structure_lock_;
  detail::spin_lock rebuild_lock_;  // one rebuild at a time (see rebalance)
  cell<std::size_t> lock_waits_{0}, rebuilds_{0};  // [stats.count]: statistics for stats()
  // Frees replaced leaves once no reader can hold them (concurrent only; a no-op otherwise).
  mutable std::conditional_t<traits::concurrent_readers, detail::reclaimer, detail::no_reclaimer> reclaimer_;
  using read_guard = typename decltype(reclaimer_)::guard;
};

}  // namespace cknn
