#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/node_store.hpp -- the kd-tree's nodes: their layout in memory, allocation, freeing
// and retirement.
//
// kd_tree's nodes are variable-sized blocks whose shape depends on the space's run-time
// dimensions, so their layout is computed once per tree (`layout_t`) and nodes are reached through
// typed accessors at byte offsets. A *link* (a child slot) carries the region of the subtree below
// it. `node_store` owns the space, the layout and the reclaimer; `subtree_builder`
// (detail/rebuild.hpp) and `kd_tree` build on it. It holds no tree of its own.
// Thread contract: allocation and the accessors are safe from any thread; the memory orders of
// the cells they return are spelled by the callers (the tags are explained in kd_tree.hpp).
//
//   node_store<T, Space, Policy, LeafSize> s{space};
//   node* leaf = s.make_leaf();           // unshared until published by a release store
//   s.retire(leaf);                       // freed once no reader can hold it
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>
#include <type_traits>
#include <utility>

#include "../policy.hpp"
#include "../space.hpp"
#include "reclaim.hpp"
#include "sync.hpp"

namespace cknn::detail {

template <class T, class Space, class Policy, std::size_t LeafSize>
class node_store {
  static_assert(space<Space>, "cknn: Space does not satisfy cknn::space (see cknn/space.hpp)");
  static_assert(LeafSize >= 2 && LeafSize <= 4096, "cknn: LeafSize must be in [2, 4096]");

 protected:
  using traits = policy_traits<Policy>;
  using scalar = typename Space::scalar;
  template <class X>
  using cell = typename traits::template cell_type<X>;

  explicit node_store(Space space) : space_(std::move(space)), layout_(space_), reclaimer_(&free_retired, this) {}
  node_store(const node_store&) = delete;
  node_store& operator=(const node_store&) = delete;
  ~node_store() = default;

  // ---- nodes and links -------------------------------------------------------------------------
  // A *link* is where a subtree hangs: its child pointer, the SO(3) context of its region and the
  // region's cells. The root link is a block of its own; a branch holds two links, a volume node
  // four, in one allocation with the branch: header | body | links. A leaf is header | body |
  // keys | values. Sizes depend on the space's run-time dimensions, so offsets live in `layout_`.
  enum class node_kind : std::uint8_t { leaf, branch, volume };
  static constexpr std::size_t context_bytes = std::max<std::size_t>(1, Space::context_size);
  using context_t = std::array<std::int8_t, context_bytes>;

  struct node : retired_link {  // the link chains the node once it is retired
    explicit node(node_kind k) noexcept : kind(k) {}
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
  scalar* key_at(const node* leaf, std::size_t i) const noexcept { return keys(leaf) + i * layout_.dim; }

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
  static void free_retired(retired_link* p, const void* store) noexcept {
    static_cast<const node_store*>(store)->free_node(static_cast<node*>(p));
  }
  /// Frees n once no reader can hold it (at once where no reader runs concurrently). Never throws.
  void retire(node* n) noexcept {
    if constexpr (traits::concurrent_readers) reclaimer_.retire(n);
    else free_node(n);
  }

  /// [region.grow]: grows link l's region to hold region point rp. Relaxed CAS-min/max (see
  /// detail/sync.hpp); made visible by the [leaf.publish] or [branch.publish] that follows.
  void grow(link& l, const scalar* rp) const noexcept { space_.region_grow(region(&l), l.context.data(), rp); }

  /// Appends value i of leaf `from` to the unshared leaf `to`, growing the unshared link `into`
  /// (if any) with region point rp.
  void append(node* to, link* into, const node* from, std::size_t i, const scalar* rp = nullptr) const {
    leaf_body& leaf = as_leaf(to);
    const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);  // `to` is not shared yet
    ::new (values(to) + m) T(values(from)[i]);
    std::copy(key_at(from, i), key_at(from, i) + layout_.dim, key_at(to, m));
    if (into) grow(*into, rp);
    leaf.size.store(m + 1, std::memory_order_relaxed);  // published by [branch.publish]
  }

  /// Appends value v with stored key `key` to the unshared leaf `to`.
  void append_value(node* to, const T& v, const scalar* key) const {
    leaf_body& leaf = as_leaf(to);
    const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);  // `to` is not shared yet
    ::new (values(to) + m) T(v);
    std::copy(key, key + layout_.dim, key_at(to, m));
    leaf.size.store(m + 1, std::memory_order_relaxed);  // published by the store that links `to`
  }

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


  Space space_;
  layout_t layout_;
  // Frees replaced nodes once no reader can hold them (concurrent only; a no-op otherwise).
  mutable std::conditional_t<traits::concurrent_readers, reclaimer, no_reclaimer> reclaimer_;
  using read_guard = typename decltype(reclaimer_)::guard;
};

}  // namespace cknn::detail
