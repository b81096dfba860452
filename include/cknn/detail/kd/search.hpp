#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/search.hpp -- queries (Algorithm 4) and the walk over every value.
//
// A search visits the subtree of a link only if the space's lower bound on the distance from the
// query to the link's region can still beat the result set; a branch bounds both children from
// the links inside it (one node, no child touched) and visits the nearer first. A leaf's slots
// below the size it acquired are complete; erased slots are skipped. Nothing here writes shared
// memory or waits: queries are wait-free.
// Thread contract: search and walk may overlap every operation but clear, assignment and
// destruction; the caller holds a read guard (and the shared structure lock under locked).
//
//   detail::nearest_one<Space, T> set;
//   search(c, q, set);
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <utility>

#include "layout.hpp"

namespace cknn::detail::kd {

/// Reduced lower bound on the distance from q to the keys below link l or, where the space can
/// stop early (feature::capped_bound), some value above cap once the bound exceeds it.
template <class C>
typename C::scalar bound(const C& c, const typename C::link& l, const typename C::scalar* q,
                         typename C::scalar cap) noexcept {
  return reduced_bound(c.space, c.layout.view(l), q, cap);
}

template <class C, class Set>
void visit(const C& c, const node* n, const typename C::scalar* q, Set& set) {
  using scalar = typename C::scalar;
  const auto& lay = c.layout;
  switch (lay.kind(n)) {
    case node_kind::leaf: {
      // [leaf.read] acquire: pairs with [leaf.publish]; slots below m are complete.
      const std::uint32_t m = lay.leaf(n).size.load(std::memory_order_acquire);
      // The hot loop walks the slots by pointer and reports its reads itself (key_at and
      // value_at would recompute each slot's address).
      const scalar* k = lay.key_address(n, 0);
      const auto* v = lay.value_address(n, 0);
      // Only a candidate within the cap can enter the set, so only those are offered.
      scalar cap = set.cap();
      for (std::uint32_t i = 0; i < m; ++i, k += lay.dim) {
        if (lay.erased(n, i)) continue;
        C::plain_memory::read(k, lay.dim * sizeof(scalar));
        const scalar rd = reduced_distance(c.space, q, k, cap);
        if (rd <= cap) {
          C::plain_memory::read(v + i, sizeof(v[i]));
          set.offer(rd, v[i]);
          cap = set.cap();
        }
      }
      return;
    }
    case node_kind::branch: {
      const auto* l0 = lay.link_of(n, 0);
      const auto* l1 = lay.link_of(n, 1);
      const scalar cap = set.prune_cap();  // bounds only: distances stay capped by set.cap()
      scalar b0 = bound(c, *l0, q, cap), b1 = bound(c, *l1, q, cap);
      if (b1 < b0) std::swap(l0, l1), std::swap(b0, b1);  // nearer child first
      if (set.admits(b0))
        visit(c, l0->child.load(std::memory_order_acquire), q, set);  // [child.read]
      // re-checked: the first child may have tightened the results
      if (set.admits(b1))
        visit(c, l1->child.load(std::memory_order_acquire), q, set);  // [child.read]
      return;
    }
    case node_kind::volume: {
      std::array<std::pair<scalar, const typename C::link*>, 4> kids;
      const scalar cap = set.prune_cap();
      for (std::size_t v = 0; v < 4; ++v)
        kids[v] = {bound(c, *lay.link_of(n, v), q, cap), lay.link_of(n, v)};
      std::sort(kids.begin(), kids.end(),
                [](const auto& a, const auto& b) { return a.first < b.first; });
      for (const auto& [b, l] : kids)
        if (set.admits(b))
          visit(c, l->child.load(std::memory_order_acquire), q, set);  // [child.read]
      return;
    }
  }
}

/// Offers set every live value below the root that it admits.
template <class C, class Set>
void search(const C& c, const typename C::scalar* q, Set& set) {
  if (set.admits(bound(c, *c.root, q, set.prune_cap())))
    visit(c, c.root->child.load(std::memory_order_acquire), q, set);  // [child.read]
}

/// Calls f(const T&) for every live value below n.
template <class C, class F>
void walk(const C& c, const node* n, F& f) {
  const auto& lay = c.layout;
  if (lay.kind(n) == node_kind::leaf) {
    const std::uint32_t m = lay.leaf(n).size.load(std::memory_order_acquire);  // [leaf.read]
    for (std::uint32_t i = 0; i < m; ++i)
      if (!lay.erased(n, i)) f(lay.value_at(n, i));
    return;
  }
  for (std::size_t i = 0; i < arity(n); ++i)  // [child.read]
    walk(c, lay.link_of(n, i)->child.load(std::memory_order_acquire), f);
}

}  // namespace cknn::detail::kd
