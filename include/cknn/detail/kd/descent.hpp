#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/kd/descent.hpp -- which child of a node a key goes to.
//
// A binary branch sends region points whose coordinate on its axis is below the split to link 0
// and above it to link 1; an insert sends a tie (coordinate == split) to a random side, so that
// equal keys spread over both children instead of piling into one, which is why a search for a
// stored key must try both sides of a tie. A volume node sends each key to the volume its
// coordinate names. Nodes on the way are immutable, so no step reads shared mutable state.
// Thread contract: every function is safe from any thread (tie_bit draws from a thread-local
// generator).
//
//   std::size_t i = insert_child(c, n, rp);    // n a branch or volume node
#include <cstddef>
#include <cstdint>

#include "layout.hpp"
#include "region.hpp"

namespace cknn::detail::kd {

/// A pseudo-random bit from a per-thread xorshift64 generator.
inline std::size_t tie_bit() noexcept {
  thread_local std::uint64_t state =
      0x9e3779b97f4a7c15ull ^ reinterpret_cast<std::uintptr_t>(&state);
  state ^= state << 13, state ^= state >> 7, state ^= state << 17;
  return static_cast<std::size_t>(state >> 63);
}

/// The child of branch or volume node n that an insert of region point rp takes.
template <class C>
std::size_t insert_child(const C& c, const node* n, const typename C::scalar* rp) noexcept {
  if (c.layout.kind(n) == node_kind::volume) return volume_of(c.layout.volume(n).axis, rp);
  const auto& b = c.layout.branch(n);
  const typename C::scalar x = rp[b.axis];
  if (x < b.split) return 0;
  if (x > b.split) return 1;
  return tie_bit();
}

/// The child of branch or volume node n that a stored key with region point rp lies below, into
/// `child`; false for a tie (rp's coordinate equals n's split), where it may lie below either.
template <class C>
bool stored_child(const C& c, const node* n, const typename C::scalar* rp,
                  std::size_t& child) noexcept {
  if (c.layout.kind(n) == node_kind::volume) {
    child = volume_of(c.layout.volume(n).axis, rp);
    return true;
  }
  const auto& b = c.layout.branch(n);
  const typename C::scalar x = rp[b.axis];
  child = x < b.split ? 0 : 1;
  return x != b.split;
}

}  // namespace cknn::detail::kd
