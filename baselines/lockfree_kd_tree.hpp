#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// baselines/lockfree_kd_tree.hpp -- the paper's prior work: a point-per-node lock-free kd-tree.
//
// Every node holds exactly one value and splits space for its children: a binary node at its own
// key's coordinate on one axis, an SO(3) volume node into the four volumes of cknn's so3 space.
// There are no leaves and no locks: an insert walks down to a null child pointer and CASes a new,
// fully built node onto it; a failed CAS means another insert won that slot, and the walk goes on
// below the winner. Because a node never changes after publication except for its region (which
// only grows) and its null children (which are set once), queries need no synchronisation beyond
// acquire loads and are wait-free; inserts are lock-free. This is the structure the batched
// kd_tree replaces (the paper's section 4.1): splits are chosen from one point, not a leaf's
// median, so the tree is less balanced and a query visits a branch per value instead of scanning a
// leaf.
//
// It works in any cknn space (R^n, SO(3), products such as se3): keys are stored and compared in
// the space's stored form, regions use the space protocol (cknn/space.hpp), and the split of a new
// node is the space's best_split of the region it is inserted into.
//
// Thread contract: insert, nearest, within, size may overlap from any threads. Once insert(v) has
// returned in thread A and A has published that fact to thread B, every later query of B finds v;
// a query never returns a value that was not inserted, and every distance is exact. Destruction is
// never thread-safe. Memory is freed only with the tree (nothing is ever replaced).
//
//   cknn_baselines::lockfree_kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
//   tree.insert({1, 2, 3});                       // from any thread
//   auto n = tree.nearest({1, 2, 2.5});           // std::optional<cknn::neighbor<...>>
#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <memory>
#include <new>
#include <optional>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

#include <cknn/detail/kd/layout.hpp>
#include <cknn/detail/results.hpp>
#include <cknn/detail/sync.hpp>
#include <cknn/neighbor.hpp>
#include <cknn/space.hpp>

namespace cknn_baselines {

/// Shape of a lockfree_kd_tree (taken while no insert runs).
struct lockfree_stats {
  std::size_t values = 0;  ///< nodes, one value each
  std::size_t depth = 0;   ///< longest root-to-node path, in nodes
  std::size_t bytes = 0;   ///< node memory
};

// cknn's own scratch buffer and atomic cell serve here too: a region cell's lower/raise are
// relaxed CAS loops that only move outward ([lf.region.grow]), published by [lf.child.publish].
using cknn::detail::scratch;
template <class S>
using region_cell = cknn::detail::cell<S, cknn::detail::std_atomics>;

template <class T, class Space, class KeyOf = std::identity>
class lockfree_kd_tree {
  static_assert(cknn::space<Space>, "lockfree_kd_tree: Space must satisfy cknn::space");
  static_assert(std::is_copy_constructible_v<T>, "lockfree_kd_tree: values must be copyable");
  using scalar = typename Space::scalar;
  using cell = region_cell<scalar>;
  static constexpr std::size_t context_bytes =
      std::max<std::size_t>(1, cknn::detail::context_size_of<Space>());
  using context_t = std::array<std::int8_t, context_bytes>;
  /// Volume nodes (four children) exist only in spaces with an SO(3) component.
  static constexpr std::size_t max_children = cknn::detail::context_size_of<Space>() > 0 ? 4 : 2;

 public:
  using value_type = T;
  using key_type = typename Space::key_type;
  using distance_type = typename Space::distance_type;
  using neighbor_type = cknn::neighbor<T, distance_type>;

  explicit lockfree_kd_tree(Space space = {}, KeyOf key_of = {})
      : space_(std::move(space)),
        key_of_(std::move(key_of)),
        dim_(space_.dimension()),
        rp_(space_.region_point_size()),
        box_(cknn::detail::box_size_of(space_)),
        cells_(2 * box_) {
    key_off_ = align_up(sizeof(node), alignof(scalar));
    region_off_ = align_up(key_off_ + dim_ * sizeof(scalar), alignof(cell));
    node_bytes_ = align_up(region_off_ + cells_ * sizeof(cell), alignof(node));
    cknn::detail::kd::clear_context(space_, root_context_.data());  // outside any volume
  }
  lockfree_kd_tree(const lockfree_kd_tree&) = delete;
  lockfree_kd_tree& operator=(const lockfree_kd_tree&) = delete;
  ~lockfree_kd_tree() { destroy(root_.load(std::memory_order_relaxed)); }  // not shared any more

  /// Inserts a copy of value; lock-free. Throws: std::invalid_argument for an invalid key (nothing
  /// changes); std::bad_alloc (nothing is published; regions on the path may have grown).
  void insert(const T& value) {
    scratch<scalar> flat(dim_), rp(rp_);
    space_.encode(std::invoke(key_of_, value), flat.data());
    space_.to_region_point(flat.data(), rp.data());
    node* fresh = nullptr;
    std::atomic<node*>* slot = &root_;
    const node* parent = nullptr;
    context_t ctx = root_context_;
    for (;;) {
      // [lf.child.read] acquire: pairs with [lf.child.publish]; a node read here is fully built.
      node* n = slot->load(std::memory_order_acquire);
      if (!n) {
        if (!fresh)
          fresh = make_node(value, flat.data(), ctx, parent);
        else
          rechoose_split(fresh, ctx, parent);  // lost a race one level up: new parent
        // [lf.child.publish] release on success: the node (key, value, split, region) and every
        // region grown on the way down are visible to whoever acquires this pointer; pairs with
        // [lf.child.read]. acquire on failure: the winner's node is read next, so it must be
        // complete (pairs with the winner's release). LINEARIZES insert.
        if (slot->compare_exchange_strong(n, fresh, std::memory_order_release,
                                          std::memory_order_acquire)) {
          // [lf.size] relaxed: a statistic, nothing is published through it.
          size_.fetch_add(1, std::memory_order_relaxed);
          return;
        }
      }
      // n is a published node: grow its region, then go below it.
      cknn::detail::kd::grow_box<0>(region(n), box_, rp.data());  // [lf.region.grow]
      const std::size_t c = child_of(n, rp.data());
      if (n->volume_split)
        cknn::detail::kd::enter_volume(space_, ctx.data(), n->axis, static_cast<int>(c));
      parent = n;
      slot = &n->child[c];
    }
  }

  /// Completed inserts ([lf.size]; may lag what queries already see).
  std::size_t size() const noexcept { return size_.load(std::memory_order_relaxed); }
  bool empty() const noexcept { return size() == 0; }

  /// The nearest value, or nullopt if empty. Wait-free. Throws: std::invalid_argument (key).
  std::optional<neighbor_type> nearest(const key_type& key) const {
    scratch<scalar> q(dim_);
    space_.encode(key, q.data());
    one_set set;
    search(q.data(), set);
    if (!set.best) return std::nullopt;
    return neighbor_type{*set.best, space_.unreduce(set.rd)};
  }
  /// The k nearest values, sorted, into out. Throws: std::invalid_argument (key).
  void nearest(const key_type& key, std::size_t k, std::vector<neighbor_type>& out) const {
    nearest(key, k, std::numeric_limits<distance_type>::infinity(), out);
  }
  /// The k nearest values within radius, sorted, into out.
  /// Throws: std::invalid_argument for an invalid key or a negative or NaN radius.
  void nearest(const key_type& key, std::size_t k, distance_type radius,
               std::vector<neighbor_type>& out) const {
    check_radius(radius);
    scratch<scalar> q(dim_);
    space_.encode(key, q.data());
    out.clear();
    if (k == 0) return;
    k_set set{k, limit(radius), out};
    search(q.data(), set);
    finish(radius, out);
  }
  /// Every value within radius, sorted, into out.
  /// Throws: std::invalid_argument for an invalid key or a negative or NaN radius.
  void within(const key_type& key, distance_type radius, std::vector<neighbor_type>& out) const {
    nearest(key, std::numeric_limits<std::size_t>::max(), radius, out);
  }

  /// Depth and memory. Not to be called beside inserts.
  lockfree_stats stats() const {
    lockfree_stats s;
    std::vector<std::pair<const node*, std::size_t>> todo;
    if (const node* r = root_.load(std::memory_order_acquire))
      todo.push_back({r, 1});  // [lf.child.read]
    while (!todo.empty()) {
      const auto [n, d] = todo.back();
      todo.pop_back();
      ++s.values, s.depth = std::max(s.depth, d), s.bytes += node_bytes_;
      for (const auto& c : n->child)
        if (const node* m = c.load(std::memory_order_acquire))
          todo.push_back({m, d + 1});  // [lf.child.read]
    }
    return s;
  }

 private:
  // A node is one allocation: node | key (dim_ scalars, stored form) | region (cells_ cells).
  struct node {
    // [lf.child.publish]/[lf.child.read]: null until one insert CASes a complete node in; never
    // changes again. child[c] holds keys on side c of the split (volume c for a volume node).
    std::array<std::atomic<node*>, max_children> child{};
    T value;               // immutable after publication
    scalar split{};        // immutable: the node's own coordinate on `axis` (binary nodes)
    std::uint32_t axis{};  // immutable
    bool volume_split{};   // immutable: four children by SO(3) volume instead of two
    context_t context{};   // immutable: the SO(3) volumes this node's region lies in
    explicit node(const T& v) : value(v) {}
  };

  static constexpr std::size_t align_up(std::size_t n, std::size_t a) {
    return (n + a - 1) / a * a;
  }
  scalar* key(const node* n) const noexcept {
    return std::launder(
        reinterpret_cast<scalar*>(reinterpret_cast<char*>(const_cast<node*>(n)) + key_off_));
  }
  cknn::detail::kd::cell_region<scalar, cell, 0> view(const node* n) const noexcept {
    return {region(n), n->context.data(), box_};
  }
  cell* region(const node* n) const noexcept {
    return std::launder(
        reinterpret_cast<cell*>(reinterpret_cast<char*>(const_cast<node*>(n)) + region_off_));
  }

  /// A complete, unpublished node for a key that will hang below `parent` in context ctx.
  node* make_node(const T& value, const scalar* flat, const context_t& ctx,
                  const node* parent) const {
    void* mem = ::operator new (node_bytes_, std::align_val_t{alignof(node)});
    node* n;
    try {
      n = ::new (mem) node(value);
    } catch (...) {
      ::operator delete (mem, std::align_val_t{alignof(node)});
      throw;
    }
    std::copy(flat, flat + dim_, key(n));
    for (std::size_t i = 0; i < cells_; ++i) ::new (region(n) + i) cell();
    rechoose_split(n, ctx, parent);
    return n;
  }
  /// (Re)sets an unpublished node's context, region (its own key) and split. The split axis is
  /// the space's best split of the parent's region (the box the node falls into) when the node
  /// shares the parent's context, else of the node's own region (below a volume split).
  void rechoose_split(node* n, const context_t& ctx, const node* parent) const {
    scratch<scalar> rp(rp_);
    space_.to_region_point(key(n), rp.data());
    cknn::detail::kd::clear_box<0>(region(n), box_);  // unpublished: plain stores suffice
    n->context = ctx;
    cknn::detail::kd::grow_box<0>(region(n), box_, rp.data());
    const bool same = parent && parent->context == ctx;
    const cknn::split_candidate<scalar> cand =
        same ? space_.best_split(view(parent)) : space_.best_split(view(n));
    n->axis = static_cast<std::uint32_t>(cand.axis);
    n->volume_split = cknn::detail::kd::is_volume_axis(space_, cand.axis);
    n->split = n->volume_split ? scalar(0) : rp.data()[cand.axis];
  }

  /// The child slot a region point belongs to. Ties with the split go to a pseudo-random side,
  /// so that equal keys do not form a chain.
  std::size_t child_of(const node* n, const scalar* rp) const noexcept {
    if (n->volume_split) return cknn::detail::kd::volume_of(n->axis, rp);
    const scalar c = rp[n->axis];
    if (c < n->split) return 0;
    if (c > n->split) return 1;
    thread_local std::uint64_t state =
        0x2545f4914f6cdd1dull ^ reinterpret_cast<std::uintptr_t>(&state);
    state ^= state << 13, state ^= state >> 7, state ^= state << 17;  // xorshift64
    return static_cast<std::size_t>(state >> 63);
  }

  void destroy(node* root) const noexcept {
    std::vector<node*> todo;
    if (root) todo.push_back(root);
    while (!todo.empty()) {
      node* n = todo.back();
      todo.pop_back();
      for (auto& c : n->child)
        if (node* m = c.load(std::memory_order_relaxed)) todo.push_back(m);  // not shared any more
      n->~node();
      ::operator delete (static_cast<void*>(n), std::align_val_t{alignof(node)});
    }
  }

  // ---- queries: reduced distances, as cknn's result sets (cknn/space.hpp) ----------------------
  static void check_radius(distance_type r) {
    if (!(r >= 0))
      throw std::invalid_argument("lockfree_kd_tree: radius " + std::to_string(r) +
                                  " is invalid (must be >= 0 and not NaN)");
  }
  /// Reduced cut-off for a true radius, widened so that rounding never drops a key within it.
  scalar limit(distance_type r) const {
    if (std::isinf(r)) return r;
    return space_.reduce(r) * (1 + 64 * std::numeric_limits<scalar>::epsilon()) +
           std::numeric_limits<scalar>::denorm_min();
  }
  struct one_set {
    scalar rd = std::numeric_limits<scalar>::infinity();
    const T* best = nullptr;
    bool admits(scalar b) const noexcept { return b < rd; }
    void offer(scalar d, const T& v) noexcept {
      if (d < rd) rd = d, best = &v;
    }
  };
  /// Up to k nearest within a reduced cut-off, kept in the caller's `out` as a max-heap on
  /// reduced distance (so that its capacity is reused across queries).
  struct k_set {
    std::size_t k;
    scalar cut;
    std::vector<neighbor_type>& heap;
    bool admits(scalar b) const noexcept {
      return b <= cut && (heap.size() < k || b < heap.front().distance);
    }
    void offer(scalar d, const T& v) {
      if (!(d <= cut)) return;
      if (heap.size() < k) {
        heap.push_back(neighbor_type{v, d});
        std::push_heap(heap.begin(), heap.end(), by_distance);
      } else if (d < heap.front().distance) {
        std::pop_heap(heap.begin(), heap.end(), by_distance);
        heap.back() = neighbor_type{v, d};
        std::push_heap(heap.begin(), heap.end(), by_distance);
      }
    }
  };
  static bool by_distance(const neighbor_type& a, const neighbor_type& b) noexcept {
    return a.distance < b.distance;
  }
  /// Sorts the heap, turns reduced distances into true ones and drops those past the radius.
  void finish(distance_type radius, std::vector<neighbor_type>& out) const {
    std::sort_heap(out.begin(), out.end(), by_distance);
    for (auto& n : out) n.distance = space_.unreduce(n.distance);
    while (!out.empty() && out.back().distance > radius) out.pop_back();
  }

  template <class Set>
  void search(const scalar* q, Set& set) const {
    const node* root = root_.load(std::memory_order_acquire);  // [lf.child.read]
    if (root) visit(root, q, set, bound(root, q));
  }
  scalar bound(const node* n, const scalar* q) const noexcept {
    // [lf.region.read] relaxed: every growth an insert made is sequenced before its
    // [lf.child.publish]; for every insert that happened before this query the region read here
    // already holds its key, and concurrent inserts may or may not be seen.
    return space_.region_rbound(view(n), q);
  }
  template <class Set>
  void visit(const node* n, const scalar* q, Set& set, scalar b) const {
    if (!set.admits(b)) return;
    set.offer(space_.rdistance(q, key(n)), n->value);
    std::array<std::pair<scalar, const node*>, max_children> kids{};
    std::size_t m = 0;
    for (const auto& c : n->child)
      if (const node* k = c.load(std::memory_order_acquire))  // [lf.child.read]
        kids[m++] = {bound(k, q), k};
    for (std::size_t i = 1; i < m; ++i)  // nearer child first (insertion sort of <= 4)
      for (std::size_t j = i; j > 0 && kids[j].first < kids[j - 1].first; --j)
        std::swap(kids[j], kids[j - 1]);
    for (std::size_t i = 0; i < m; ++i) visit(kids[i].second, q, set, kids[i].first);
  }

  Space space_;
  [[no_unique_address]] KeyOf key_of_;
  std::size_t dim_, rp_, box_, cells_;
  std::size_t key_off_ = 0, region_off_ = 0, node_bytes_ = 0;
  context_t root_context_{};
  std::atomic<node*> root_{nullptr};  // [lf.child.publish]/[lf.child.read], as a child slot
  alignas(64) std::atomic<std::size_t> size_{0};  // [lf.size]
};

}  // namespace cknn_baselines
