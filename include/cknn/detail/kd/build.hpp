#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/build.hpp -- building a balanced subtree from a set of entries.
//
// `build_all` makes a balanced subtree over a set of entries -- values already stored in leaves
// (a rebuild) or new values (a bulk insert) -- splitting each binary node at the leaf boundary
// nearest the median, so that every leaf but one is full, and a volume axis four ways. Entries
// are kept in position order: a split writes its children's entries, each side at consecutive
// positions within the node's own, into the other of two generations of buffers, so every pass
// over a subtree's entries reads memory in order, and sibling subtrees own disjoint positions
// (threads that build them share nothing). Binary splits of at least parallel_build_min entries
// build their halves on two threads.
// Thread contract: a build touches only the nodes it makes, which stay unshared until the caller
// publishes the result; the input is only read.
//
//   const kd::value_input<C> in{values, keys, region_points};
//   node* fresh = kd::build_all(c, in, n, c.root->context, nullptr, threads);
#include <algorithm>
#include <array>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <memory>
#include <thread>
#include <utility>
#include <vector>

#include "nodes.hpp"

namespace cknn::detail::kd {

/// Most values a built leaf receives (rebuilds and bulk inserts alike): full, because rebuilds
/// come from sorted streams and erase surveys, whose leaves mostly never receive another key; a
/// built leaf that does receive one simply splits.
template <std::size_t LeafSize>
inline constexpr std::size_t built_fill = LeafSize;

/// Entries of a rebuild: entry e is slot index[e] of leaf[e].
template <class C>
struct stored_input {
  const std::vector<const node*>& leaf;
  const std::vector<std::uint32_t>& index;
  const std::vector<typename C::scalar>& rps;  // entry e's region point at e * rp
  const typename C::scalar* region_points() const noexcept { return rps.data(); }
  void append_to(const C& c, node* to, std::uint32_t e) const {
    append(c, to, nullptr, leaf[e], index[e]);
  }
};
/// Entries of a bulk insert: entry e is value[e] with stored key key + e * dim.
template <class C>
struct value_input {
  const typename C::value_type* value;
  const typename C::scalar* key;
  const typename C::scalar* rps;  // entry e's region point at e * rp
  const typename C::scalar* region_points() const noexcept { return rps; }
  void append_to(const C& c, node* to, std::uint32_t e) const {
    append_value(c, to, value[e], key + std::size_t{e} * c.layout.dim);
  }
};

/// Entries from which a binary split hands its second half to another thread: below this, a
/// thread start costs more than the half it would take.
inline constexpr std::size_t parallel_build_min = std::size_t{1} << 14;

template <class C>
struct build_buffers {
  using scalar = typename C::scalar;
  std::unique_ptr<std::uint32_t[]> id[2];                     // the input entry at each position
  std::unique_ptr<scalar[]> rps[2];                           // its region point, at position * rp
  std::unique_ptr<std::pair<scalar, std::uint32_t>[]> keyed;  // a split's (coordinate, position)
};
/// One generation: entry id[p] of the input (p itself where id is null) at position p.
template <class Scalar>
struct generation {
  const std::uint32_t* id;
  const Scalar* rps;
};

/// The subtree over positions [lo, hi) of generation `from`, whose link lies in context ctx; its
/// splits write generation `next` (0 or 1) of `buf`. Otherwise as build_all.
template <class C, class Input>
node* build(const C& c, const Input& in, build_buffers<C>& buf, generation<typename C::scalar> from,
            int next, std::size_t lo, std::size_t hi, const typename C::context_t& ctx,
            typename C::link* into, std::size_t threads) {
  using scalar = typename C::scalar;
  constexpr std::size_t fill = built_fill<C::leaf_size>;
  const auto& lay = c.layout;
  const std::size_t m = hi - lo;
  auto rp = [&](std::size_t p) { return from.rps + p * lay.rp(); };
  auto entry = [&](std::size_t p) { return from.id ? from.id[p] : static_cast<std::uint32_t>(p); };
  // The entries' box, once, in plain cells (nothing here is shared): it sets `into` and chooses
  // the split.
  const auto cells = std::make_unique<cell<scalar, no_atomics>[]>(lay.region_cells());
  lay.clear_box(cells.get());
  for (std::size_t p = lo; p < hi; ++p) lay.grow_box(cells.get(), rp(p));
  if (into)  // unshared until published: plain copies of the cells
    for (std::size_t i = 0; i < lay.region_cells(); ++i)
      lay.region(into)[i].store(cells[i].load(std::memory_order_relaxed),
                                std::memory_order_relaxed);
  if (m <= fill) {
    node* leaf = make_leaf(c);
    try {
      for (std::size_t p = lo; p < hi; ++p) in.append_to(c, leaf, entry(p));
    } catch (...) {
      free_node(lay, leaf);
      throw;
    }
    return leaf;
  }
  std::uint32_t* const to_id = buf.id[next].get();
  scalar* const to_rps = buf.rps[next].get();
  const generation<scalar> to{to_id, to_rps};  // what the children read, once written
  auto move_to = [&](std::size_t p,
                     std::size_t q) {  // the entry at position p of `from` to q of `to`
    to_id[q] = entry(p);
    std::copy(rp(p), rp(p) + lay.rp(), to_rps + q * lay.rp());
  };
  auto child = [&](std::size_t clo, std::size_t chi, typename C::link* l, std::size_t t) {
    return build(c, in, buf, to, 1 - next, clo, chi, c.layout.context(*l), l, t);
  };
  const typename C::layout_type::plain_region_type box{cells.get(), ctx.data(), lay.box()};
  const std::size_t axis = c.space.best_split(box).axis;
  node* n = nullptr;
  try {
    if (is_volume_axis(c.space, axis)) {
      std::array<std::size_t, 5>
          start{};  // volume v's positions: [lo + start[v], lo + start[v + 1])
      for (std::size_t p = lo; p < hi; ++p) ++start[volume_of(axis, rp(p)) + 1];
      for (std::size_t v = 1; v < 5; ++v) start[v] += start[v - 1];
      std::array<std::size_t, 4> at{start[0], start[1], start[2], start[3]};
      for (std::size_t p = lo; p < hi; ++p) move_to(p, lo + at[volume_of(axis, rp(p))]++);
      n = make_volume(c, axis, ctx);
      for (std::size_t v = 0; v < 4; ++v) {
        auto* l = lay.link_of(n, v);  // unshared
        l->child.store(child(lo + start[v], lo + start[v + 1], l, threads),
                       std::memory_order_relaxed);
      }
      return n;
    }
    // Full leaves: the first half takes ceil(leaves / 2) leaves' worth of entries, so every leaf
    // but the last is full.
    const std::size_t leaves = (m + fill - 1) / fill;
    const std::size_t half = fill * ((leaves + 1) / 2);
    std::pair<scalar, std::uint32_t>* const keyed = buf.keyed.get() + lo;
    for (std::size_t p = lo; p < hi; ++p)
      keyed[p - lo] = {rp(p)[axis], static_cast<std::uint32_t>(p)};
    std::nth_element(keyed, keyed + half, keyed + m,
                     [](const auto& x, const auto& y) { return x.first < y.first; });
    const scalar high = keyed[half].first;
    scalar low = keyed[0].first;
    for (std::size_t i = 1; i < half; ++i) low = std::max(low, keyed[i].first);
    for (std::size_t i = 0; i < m; ++i) move_to(keyed[i].second, lo + i);
    n = make_branch(c, axis, std::clamp(low + (high - low) / 2, low, high), ctx);
    const std::size_t mid = lo + half;
    auto* left_link = lay.link_of(n, 0);
    auto* right_link = lay.link_of(n, 1);
    if (threads > 1 && m >= parallel_build_min) {
      // The second half on a thread of its own; both halves write disjoint, unshared nodes.
      const std::size_t left_threads = threads / 2;
      node* right = nullptr;
      std::exception_ptr right_error;
      std::thread other([&] {
        try {
          right = child(mid, hi, right_link, threads - left_threads);
        } catch (...) {
          right_error = std::current_exception();
        }
      });  // if it cannot start, std::system_error propagates before anything was built
      node* left = nullptr;
      std::exception_ptr left_error;
      try {
        left = child(lo, mid, left_link, left_threads);
      } catch (...) {
        left_error = std::current_exception();
      }
      other.join();  // the thread's nodes and region cells happen before this returns
      left_link->child.store(left, std::memory_order_relaxed);  // unshared
      right_link->child.store(right, std::memory_order_relaxed);
      if (left_error) std::rethrow_exception(left_error);
      if (right_error) std::rethrow_exception(right_error);
      return n;
    }
    left_link->child.store(child(lo, mid, left_link, 1), std::memory_order_relaxed);  // unshared
    right_link->child.store(child(mid, hi, right_link, 1), std::memory_order_relaxed);
    return n;
  } catch (...) {
    if (n) free_subtree(lay, n);  // children stored so far; unset links hold null
    throw;
  }
}

/// A balanced subtree over all m entries of `in` (a stored_input or value_input), whose link lies
/// in context ctx; grows `into` (if any) with the entries. Runs on up to `threads` threads. Frees
/// what it made if anything throws.
template <class C, class Input>
node* build_all(const C& c, const Input& in, std::size_t m, const typename C::context_t& ctx,
                typename C::link* into, std::size_t threads = 1) {
  build_buffers<C> buf;
  if (m > built_fill<C::leaf_size>) {  // a single leaf reads the input directly
    // Uninitialised: every element is written before it is read.
    for (int g = 0; g < 2; ++g) {
      buf.id[g] = std::make_unique_for_overwrite<std::uint32_t[]>(m);
      buf.rps[g] = std::make_unique_for_overwrite<typename C::scalar[]>(m * c.layout.rp());
    }
    buf.keyed = std::make_unique_for_overwrite<std::pair<typename C::scalar, std::uint32_t>[]>(m);
  }
  const generation<typename C::scalar> first{nullptr, in.region_points()};
  return build(c, in, buf, first, 0, 0, m, ctx, into, threads);
}

}  // namespace cknn::detail::kd
