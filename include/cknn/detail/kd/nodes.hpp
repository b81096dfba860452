#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/nodes.hpp -- making, filling, freeing and retiring the kd-tree's nodes.
//
// Every node is built unshared and becomes visible through one release store of a link's child
// ([branch.publish], [leaf.compact], [rebuild.publish], [bulk.publish]). A node that readers may
// still be inside when it is replaced is retired: freed by the reclaimer once no operation that
// could have reached it runs (detail/reclaim.hpp); under the locked and single_thread policies
// no reader can be inside, and it is freed at once.
// Thread contract: allocation and filling touch only unshared nodes; retire is safe from any
// thread; free_subtree only on nodes no other thread can reach.
//
//   node* leaf = make_leaf(c);       // c: the tree's kd::core
//   append(c, leaf, nullptr, old, i);
//   retire(c, old);                  // freed once no reader can hold it
#include <cstddef>
#include <cstdint>
#include <memory>
#include <new>

#include "layout.hpp"
#include "region.hpp"

namespace cknn::detail::kd {

template <class Layout>
void* allocate(std::size_t bytes) {
  void* p = ::operator new (bytes, std::align_val_t{Layout::align});
  Layout::plain_memory::allocated(p, bytes);
  return p;
}
// Unsized: clang does not declare sized deallocation unless -fsized-deallocation is given.
template <class Layout>
void deallocate(void* p, std::size_t bytes) noexcept {
  Layout::plain_memory::freed(p, bytes);
  ::operator delete (p, std::align_val_t{Layout::align});
}

/// Destroys link l's cells. The library's cells are trivially destructible, so this does nothing
/// there; a test policy's cells may need it.
template <class Layout>
void destroy_link(const Layout& lay, typename Layout::link* l) noexcept {
  using cell = typename Layout::template cell<typename Layout::scalar>;
  if constexpr (!std::is_trivially_destructible_v<cell> ||
                !std::is_trivially_destructible_v<typename Layout::link>) {
    cell* r = lay.region(l);
    for (std::size_t i = 0; i < lay.region_cells(); ++i) r[i].~cell();
    l->~link();
  }
}

/// Frees node n (destroying a leaf's values). n must be unreachable by every other thread.
template <class Layout>
void free_node(const Layout& lay, node* n) noexcept {
  const node_kind kind = lay.kind(n);
  if (kind == node_kind::leaf) {
    using T = typename Layout::value_type;
    using body = typename Layout::leaf_body;
    const std::uint32_t m = lay.leaf(n).size.load(std::memory_order_relaxed);  // not shared now
    for (std::uint32_t i = 0; i < m; ++i) lay.value_slot(n, i)->~T();
    if constexpr (!std::is_trivially_destructible_v<body>) lay.leaf(n).~body();
    deallocate<Layout>(n, lay.leaf_bytes);
    return;
  }
  for (std::size_t c = 0; c < arity(n); ++c) destroy_link(lay, lay.link_of(n, c));
  deallocate<Layout>(n, kind == node_kind::branch ? lay.branch_bytes : lay.volume_bytes);
}
/// Frees n and everything below it (null: nothing).
template <class Layout>
void free_subtree(const Layout& lay, node* n) noexcept {
  if (!n) return;
  for (std::size_t c = 0; c < arity(n); ++c)  // relaxed: teardown, not shared
    free_subtree(lay, lay.link_of(n, c)->child.load(std::memory_order_relaxed));
  free_node(lay, n);
}
/// The reclaimer's callback: frees retired node p of the tree whose layout is `lay`.
template <class Layout>
void free_retired(retired_link* p, const void* lay) noexcept {
  free_node(*static_cast<const Layout*>(lay), static_cast<node*>(p));
}

/// Frees n once no reader can hold it (at once where no reader runs concurrently).
template <class C>
void retire(C& c, node* n) noexcept {
  if constexpr (C::concurrent_readers)
    c.reclaimer.retire(n);
  else
    free_node(c.layout, n);
}

/// Constructs an unshared link at mem: child, context, empty box.
template <class C>
typename C::link* make_link(const C& c, void* mem, const typename C::context_t& ctx,
                            node* child) noexcept {
  using link = typename C::link;
  using cell = typename C::template cell<typename C::scalar>;
  link* l = ::new (mem) link{};
  C::plain_memory::written(&l->context, sizeof(ctx));
  l->context = ctx;
  l->child.store(child, std::memory_order_relaxed);  // not shared yet
  cell* r = c.layout.region(l);
  for (std::size_t i = 0; i < c.layout.region_cells(); ++i) ::new (r + i) cell();
  c.layout.clear_box(r);
  return l;
}

template <class C>
node* make_leaf(const C& c) {
  node* n = ::new (allocate<typename C::layout_type>(c.layout.leaf_bytes)) node{node_kind::leaf};
  C::plain_memory::written(&n->kind, sizeof(node_kind));
  ::new (c.layout.body(n)) typename C::leaf_body{};
  return n;
}

/// The root link (a block of its own) over an empty leaf, in the whole space's context.
template <class C>
typename C::link* make_root_link(const C& c) {
  void* mem = allocate<typename C::layout_type>(c.layout.link_bytes);
  typename C::context_t ctx{};
  clear_context(c.space, ctx.data());
  node* leaf = nullptr;
  try {
    leaf = make_leaf(c);
  } catch (...) {
    deallocate<typename C::layout_type>(mem, c.layout.link_bytes);
    throw;
  }
  return make_link(c, mem, ctx, leaf);
}
/// Frees the root link l (not the subtree below it).
template <class C>
void free_root_link(const C& c, typename C::link* l) noexcept {
  destroy_link(c.layout, l);
  deallocate<typename C::layout_type>(l, c.layout.link_bytes);
}

/// A binary branch whose two links lie in context ctx and hold no children yet.
template <class C>
node* make_branch(const C& c, std::size_t axis, typename C::scalar split,
                  const typename C::context_t& ctx) {
  node* n =
      ::new (allocate<typename C::layout_type>(c.layout.branch_bytes)) node{node_kind::branch};
  C::plain_memory::written(&n->kind, sizeof(node_kind));
  C::plain_memory::written(c.layout.body(n), sizeof(typename C::branch_body));
  ::new (c.layout.body(n)) typename C::branch_body{split, static_cast<std::uint32_t>(axis)};
  for (std::size_t i = 0; i < 2; ++i) make_link(c, c.layout.link_memory(n, i), ctx, nullptr);
  return n;
}

/// A volume node splitting axis `axis`; link v lies in ctx with volume v entered.
template <class C>
node* make_volume(const C& c, std::size_t axis, const typename C::context_t& ctx) {
  node* n =
      ::new (allocate<typename C::layout_type>(c.layout.volume_bytes)) node{node_kind::volume};
  C::plain_memory::written(&n->kind, sizeof(node_kind));
  C::plain_memory::written(c.layout.body(n), sizeof(typename C::volume_body));
  ::new (c.layout.body(n)) typename C::volume_body{static_cast<std::uint32_t>(axis)};
  for (std::size_t v = 0; v < 4; ++v) {
    typename C::context_t inner = ctx;
    enter_volume(c.space, inner.data(), axis, static_cast<int>(v));
    make_link(c, c.layout.link_memory(n, v), inner, nullptr);
  }
  return n;
}

/// Appends value i of leaf `from` to the unshared leaf `to`, growing the unshared link `into`
/// (if any) with region point rp.
template <class C>
CKNN_ALWAYS_INLINE void append(const C& c, node* to, typename C::link* into, const node* from,
                               std::size_t i, const typename C::scalar* rp = nullptr) {
  auto& leaf = c.layout.leaf(to);
  const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);  // `to` is not shared yet
  ::new (c.layout.value_slot(to, m)) typename C::value_type(c.layout.value_at(from, i));
  const typename C::scalar* key = c.layout.key_at(from, i);
  std::copy(key, key + c.layout.dim, c.layout.key_slot(to, m));
  if (into) c.layout.grow_box(c.layout.region(into), rp);
  leaf.size.store(m + 1, std::memory_order_relaxed);  // published by [branch.publish]
}

/// Appends value v with stored key `key` to the unshared leaf `to`.
template <class C>
void append_value(const C& c, node* to, const typename C::value_type& v,
                  const typename C::scalar* key) {
  auto& leaf = c.layout.leaf(to);
  const std::uint32_t m = leaf.size.load(std::memory_order_relaxed);  // `to` is not shared yet
  ::new (c.layout.value_slot(to, m)) typename C::value_type(v);
  std::copy(key, key + c.layout.dim, c.layout.key_slot(to, m));
  leaf.size.store(m + 1, std::memory_order_relaxed);  // published by the store that links `to`
}

}  // namespace cknn::detail::kd
