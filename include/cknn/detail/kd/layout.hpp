#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/layout.hpp -- the kd-tree's nodes and links in memory, and typed access to them.
//
// Nodes are variable-sized blocks whose shape depends on the space's run-time dimensions, so
// their offsets are computed once per tree (`layout`) and nodes are reached through typed
// accessors. A *link* is where a subtree hangs: its child pointer, the immutable context of its
// region and the region's box, 2 * box cells (every lower bound, then every upper bound). The root
// link is a block of its own; a branch holds two links and a volume node four, in one allocation
// with the node: header | body | links. A leaf is header | body | keys | values. The accessors of
// plain (non-atomic) memory tell the policy's `plain_memory` what they touch: `kind`, `key_at`,
// `value_at`, `branch`, `volume` and `context` a read, `key_slot` and `value_slot` a write.
// Thread contract: the accessors are safe from any thread; the callers spell the memory orders of
// the cells they reach (the tags are listed in docs/concurrency.md).
//
//   kd::layout<T, Space, Policy, 32> lay{space};
//   auto& leaf = lay.leaf(n);                     // n->kind == node_kind::leaf
//   auto region = lay.view(*lay.link_of(b, 0));   // a region_view for the space
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <new>
#include <type_traits>

#include "../../policy.hpp"
#include "../../space.hpp"
#include "../reclaim.hpp"
#include "../sync.hpp"
#include "region.hpp"

namespace cknn::detail::kd {

enum class node_kind : std::uint8_t { leaf, branch, volume };

/// Every node starts with this header; the reclaimer chains retired nodes through its base.
struct node : retired_link {
  explicit node(node_kind k) noexcept : kind(k) {}
  node_kind kind;  // immutable
};

/// Children of a node: 0 for a leaf.
inline std::size_t arity(const node* n) noexcept {
  return n->kind == node_kind::branch ? 2 : n->kind == node_kind::volume ? 4 : 0;
}

/// A region_view over the box cells of a link, as the tree hands it to the space: the lower
/// bounds at lo, the upper bounds Rp cells further (Rp == 0: a run-time distance, `rp`). Two
/// pointers for fixed-size spaces, so it passes in registers.
template <class Scalar, class Cell, std::size_t Rp>
class cell_region {
 public:
  cell_region(const Cell* lo, const std::int8_t* context, std::size_t rp) noexcept
      : lo_(lo), context_(context) {
    if constexpr (Rp == 0)
      rp_ = rp;
    else
      (void)rp;
  }
  // [region.read] relaxed: a region grows, and shrinks only at [region.tighten] to a superset of
  // its live keys; every growth that a value's insert made is ordered before that value's
  // [leaf.publish]. So for every live value a query has synchronised with, the region it reads
  // contains that value (docs/concurrency.md, section 3).
  Scalar lo(std::size_t i) const noexcept { return lo_[i].load(std::memory_order_relaxed); }
  Scalar hi(std::size_t i) const noexcept {
    return lo_[stride() + i].load(std::memory_order_relaxed);
  }
  const std::int8_t* context() const noexcept { return context_; }
  cell_region offset(std::size_t coordinate, std::size_t byte) const noexcept {
    return {lo_ + coordinate, context_ + byte, stride()};
  }

 private:
  std::size_t stride() const noexcept {
    if constexpr (Rp == 0)
      return rp_;
    else
      return Rp;
  }
  struct none {};
  const Cell* lo_;
  const std::int8_t* context_;
  [[no_unique_address]] std::conditional_t<Rp == 0, std::size_t, none> rp_{};
};

template <class T, class Space, class Policy, std::size_t LeafSize>
class layout {
  using traits = policy_traits<Policy>;

 public:
  using value_type = T;
  using scalar = typename Space::scalar;
  using plain_memory = typename traits::plain_memory;
  template <class X>
  using cell = typename traits::template cell_type<X>;
  static constexpr std::size_t context_bytes = std::max<std::size_t>(1, context_size_of<Space>());
  using context_t = std::array<std::int8_t, context_bytes>;
  using region_type = cell_region<scalar, cell<scalar>, fixed_box_size<Space>()>;
  /// The same view over plain cells (a build's unshared box).
  using plain_region_type =
      cell_region<scalar, detail::cell<scalar, no_atomics>, fixed_box_size<Space>()>;

  struct link {
    // [child.read]/[branch.publish]: replaced (leaf -> branch, or subtree -> rebuilt subtree) by
    // a release store and read with acquire, so a reader that sees a node sees it fully built.
    cell<node*> child;
    context_t context;  // immutable: the volumes the region below lies in
    // followed by the region's box cells ([region.grow] / [region.read])
  };
  struct branch_body {
    scalar split;        // immutable: link 0's keys have coordinate <= split, link 1's >= split
    std::uint32_t axis;  // immutable
  };
  struct volume_body {
    std::uint32_t axis;  // immutable; link v holds the keys whose coordinate on axis is v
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

  static constexpr std::size_t align =
      std::max({alignof(node), alignof(link), alignof(cell<scalar>), alignof(branch_body),
                alignof(volume_body), alignof(leaf_body), alignof(T), alignof(scalar)});

  explicit layout(const Space& s)
      : dim(s.dimension()), rp_(s.region_point_size()), box_(box_size_of(s)) {
    const std::size_t region_cells = 2 * box_;
    link_region_off = align_up(sizeof(link), alignof(cell<scalar>));
    link_bytes = align_up(link_region_off + region_cells * sizeof(cell<scalar>), alignof(link));
    body_off = align_up(sizeof(node),
                        std::max({alignof(branch_body), alignof(volume_body), alignof(leaf_body)}));
    links_off =
        align_up(body_off + std::max(sizeof(branch_body), sizeof(volume_body)), alignof(link));
    keys_off = align_up(body_off + sizeof(leaf_body), alignof(scalar));
    values_off = align_up(keys_off + LeafSize * dim * sizeof(scalar), alignof(T));
    leaf_bytes = align_up(values_off + LeafSize * sizeof(T), align);
    branch_bytes = align_up(links_off + 2 * link_bytes, align);
    volume_bytes = align_up(links_off + 4 * link_bytes, align);
  }

  /// Scalars in a region point.
  std::size_t rp() const noexcept { return rp_; }
  /// Region-point coordinates a box bounds where fixed at compile time, else 0.
  static constexpr std::size_t fixed_box = fixed_box_size<Space>();
  /// Region-point coordinates a box bounds (the leading ones): a constant for fixed-size spaces.
  std::size_t box() const noexcept {
    if constexpr (fixed_box != 0)
      return fixed_box;
    else
      return box_;
  }
  /// The empty box in cells (see kd/region.hpp).
  template <class Cell>
  void clear_box(Cell* cells) const noexcept {
    kd::clear_box<fixed_box>(cells, box());
  }
  /// [region.grow] of the box in cells by region point p (see kd/region.hpp).
  template <class Cell>
  void grow_box(Cell* cells, const scalar* p) const noexcept {
    kd::grow_box<fixed_box>(cells, box(), p);
  }
  /// Cells in a region's box.
  std::size_t region_cells() const noexcept { return 2 * box(); }

  /// The box cells of link l: lower bounds at [0, rp), upper bounds at [rp, 2 rp).
  cell<scalar>* region(const link* l) const noexcept {
    return at<cell<scalar>>(l, link_region_off);
  }
  region_type view(const link& l) const noexcept { return {region(&l), context(l).data(), box()}; }
  /// The immutable context of link l.
  const context_t& context(const link& l) const noexcept {
    plain_memory::read(&l.context, sizeof(context_t));
    return l.context;
  }
  link* link_of(const node* n, std::size_t i) const noexcept {
    return at<link>(n, links_off + i * link_bytes);
  }
  /// Where link i of a node being built goes, before the link is constructed.
  void* link_memory(node* n, std::size_t i) const noexcept {
    return reinterpret_cast<char*>(n) + links_off + i * link_bytes;
  }
  /// The kind of node n (immutable).
  node_kind kind(const node* n) const noexcept {
    plain_memory::read(&n->kind, sizeof(node_kind));
    return n->kind;
  }
  /// The immutable body of branch n.
  const branch_body& branch(const node* n) const noexcept {
    plain_memory::read(body(n), sizeof(branch_body));
    return *at<branch_body>(n, body_off);
  }
  /// The immutable body of volume node n.
  const volume_body& volume(const node* n) const noexcept {
    plain_memory::read(body(n), sizeof(volume_body));
    return *at<volume_body>(n, body_off);
  }
  /// The address of slot i's key in leaf n, reporting no access (prefetches, the search's scan).
  scalar* key_address(const node* n, std::size_t i) const noexcept {
    return at<scalar>(n, keys_off) + i * dim;
  }
  /// The address of slot i's value in leaf n, reporting no access.
  T* value_address(const node* n, std::size_t i) const noexcept { return at<T>(n, values_off) + i; }
  /// Where a node's body goes, before it is constructed.
  void* body(const node* n) const noexcept { return at<char>(n, body_off); }
  /// The leaf body of n: its lock and cells (atomic under concurrent).
  leaf_body& leaf(const node* n) const noexcept { return *at<leaf_body>(n, body_off); }
  /// The stored key of slot i of leaf n, to read.
  const scalar* key_at(const node* n, std::size_t i) const noexcept {
    plain_memory::read(key_address(n, i), dim * sizeof(scalar));
    return key_address(n, i);
  }
  /// The value of slot i of leaf n, to read.
  const T& value_at(const node* n, std::size_t i) const noexcept {
    plain_memory::read(value_address(n, i), sizeof(T));
    return *value_address(n, i);
  }
  /// Slot i's key storage in leaf n, about to be written.
  scalar* key_slot(const node* n, std::size_t i) const noexcept {
    plain_memory::written(key_address(n, i), dim * sizeof(scalar));
    return key_address(n, i);
  }
  /// Slot i's value storage in leaf n, about to be constructed (or, at teardown, destroyed).
  T* value_slot(const node* n, std::size_t i) const noexcept {
    plain_memory::written(value_address(n, i), sizeof(T));
    return value_address(n, i);
  }
  /// Whether slot i of leaf n was erased.
  bool erased(const node* n, std::uint32_t i) const noexcept {
    // [erase.read] relaxed: an erase that happened before this query set the flag before that,
    // so coherence makes this load see it; a concurrent erase may or may not be seen.
    return leaf(n).erased[i].load(std::memory_order_relaxed);
  }
  /// Live (not erased) slots of leaf n.
  std::size_t live_count(const node* n) const noexcept {
    const std::uint32_t m = leaf(n).size.load(std::memory_order_acquire);  // [leaf.read]
    std::size_t live = 0;
    for (std::uint32_t i = 0; i < m; ++i) live += erased(n, i) ? 0 : 1;
    return live;
  }

  std::size_t dim;  // scalars per stored key
  std::size_t link_region_off = 0, link_bytes = 0, body_off = 0, links_off = 0, keys_off = 0;
  std::size_t values_off = 0, leaf_bytes = 0, branch_bytes = 0, volume_bytes = 0;

 private:
  std::size_t rp_, box_;
  static constexpr std::size_t align_up(std::size_t n, std::size_t a) {
    return (n + a - 1) / a * a;
  }
  template <class X>
  static X* at(const void* p, std::size_t off) noexcept {
    return std::launder(reinterpret_cast<X*>(static_cast<char*>(const_cast<void*>(p)) + off));
  }
};

}  // namespace cknn::detail::kd
