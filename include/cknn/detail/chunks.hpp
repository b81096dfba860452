#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/chunks.hpp -- where entry n of an append-only array of doubling chunks lies.
//
// Chunk c holds First << c entries and starts at entry First * (2^c - 1), so an array grows by
// adding chunks and no entry ever moves: readers may hold pointers into it while it grows.
// Thread contract: pure functions.
//
//   using index = detail::chunk_index<64>;
//   const auto [c, slot] = index::locate(n);   // entry n is slot `slot` of chunk c
#include <bit>
#include <cstddef>
#include <utility>

namespace cknn::detail {

template <std::size_t First>
struct chunk_index {
  static_assert(First > 0, "cknn: the first chunk holds at least one entry");
  /// Entries chunk c holds.
  static constexpr std::size_t capacity(std::size_t c) noexcept { return First << c; }
  /// Chunk and slot of entry n.
  static constexpr std::pair<std::size_t, std::size_t> locate(std::size_t n) noexcept {
    const std::size_t c = static_cast<std::size_t>(std::bit_width(n / First + 1)) - 1;
    return {c, n - First * ((std::size_t{1} << c) - 1)};
  }
};

}  // namespace cknn::detail
