#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/batch.hpp -- many queries in one call, on several threads, into flat outputs.
//
// `batch_nearest` answers the k nearest (optionally within a radius, optionally approximate) for
// every key of a range into one array of queries.size() * k neighbours, row i for query i, rows
// padded with a fill value where fewer than k values qualify, or hands each query's row to a
// sink that writes it where the caller wants. `batch_within` answers a radius
// query for every key into offsets + values (query i's neighbours, sorted by distance, are
// values[offsets[i], offsets[i + 1])). Both work on kd_tree and linear and run the queries on up
// to `threads` threads (0: every hardware thread), started for the call (detail/parallel.hpp says
// why there is no pool).
// Thread contract: each query is the structure's own query, so under `concurrent` a batch is
// wait-free per query and safe beside inserts and erases; every query sees at least the values
// whose insert happened before the batch started.
//
//   std::vector<cknn::neighbor<Eigen::Vector3d, double>> out(queries.size() * 8);
//   cknn::batch_nearest(tree, queries, 8, std::span(out), {{},
//   std::numeric_limits<double>::infinity()},
//                       {.threads = 2});
#include <algorithm>
#include <concepts>
#include <cstddef>
#include <iterator>
#include <limits>
#include <mutex>
#include <ranges>
#include <span>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "detail/parallel.hpp"
#include "detail/results.hpp"

namespace cknn {

/// How a batch runs: threads (0: every hardware thread), a radius bound and the approximation
/// factor of k-nearest queries (see kd_tree::nearest).
struct batch_options {
  std::size_t threads = 1;
  double radius = std::numeric_limits<double>::infinity();
  double eps = 0;
};

namespace detail {
/// Queries each batch thread takes at a time: enough to amortise handing out work.
inline constexpr std::size_t batch_grain = 64;

/// Validates every query key before any output changes. Throws: std::invalid_argument naming the
/// first invalid key's index.
template <class Tree, class Keys>
void check_queries(const Tree& tree, const Keys& queries) {
  scratch<typename Tree::space_type::scalar> flat(tree.space().dimension());
  std::size_t i = 0;
  for (const auto& q : queries) {
    try {
      tree.space().encode(q, flat.data());
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument("cknn: query " + std::to_string(i) + ": " + e.what());
    }
    ++i;
  }
}
}  // namespace detail

/// For every key of `queries` (a random-access range of keys), its k nearest values (within
/// options.radius, approximate if options.eps > 0) sorted by distance, handed to
/// sink(i, row): i is the query's index, row a std::span of at most k neighbours that lives until
/// sink returns. sink runs on the batch's threads, once per query, calls for different queries at
/// the same time; it writes the answer where the caller wants it (no intermediate array).
/// Throws: std::invalid_argument (an invalid key, radius or eps) before sink is first called;
/// std::bad_alloc; what sink throws (the batch stops handing out queries).
template <class Tree, std::ranges::random_access_range Keys, class Sink>
requires std::invocable<Sink&, std::size_t, std::span<const typename Tree::neighbor_type>>
void batch_nearest(const Tree& tree, const Keys& queries, std::size_t k, Sink&& sink,
                   const batch_options& options = {}) {
  using distance_type = typename Tree::distance_type;
  const std::size_t m = static_cast<std::size_t>(std::ranges::size(queries));
  const auto radius = static_cast<distance_type>(options.radius);
  const auto eps = static_cast<distance_type>(options.eps);
  detail::check_radius(radius);
  detail::check_eps(eps);
  detail::check_queries(tree, queries);
  if (k == 0) return;
  detail::parallel_chunks(
      options.threads, m, detail::batch_grain, [&](std::size_t b, std::size_t e) {
        std::vector<typename Tree::neighbor_type> row;
        row.reserve(k);
        for (std::size_t i = b; i < e; ++i) {
          const auto& q = *(std::ranges::begin(queries) + static_cast<std::ptrdiff_t>(i));
          // A structure without approximate search answers exactly, which meets any eps.
          if constexpr (requires { tree.nearest(q, k, radius, row, eps); })
            tree.nearest(q, k, radius, row, eps);
          else
            tree.nearest(q, k, radius, row);
          sink(i, std::span<const typename Tree::neighbor_type>(row));
        }
      });
}

/// For every key of `queries` (a random-access range of keys), its k nearest values (within
/// options.radius, approximate if options.eps > 0) sorted by distance, into
/// out[i * k, (i + 1) * k); positions past the last neighbour found hold `fill`.
/// Throws: std::invalid_argument (out.size() != queries.size() * k, an invalid key, radius or
/// eps) before any output changes; std::bad_alloc.
template <class Tree, std::ranges::random_access_range Keys>
void batch_nearest(const Tree& tree, const Keys& queries, std::size_t k,
                   std::span<typename Tree::neighbor_type> out,
                   const typename Tree::neighbor_type& fill, const batch_options& options = {}) {
  const std::size_t m = static_cast<std::size_t>(std::ranges::size(queries));
  if (out.size() != m * k)
    throw std::invalid_argument("cknn::batch_nearest: out holds " + std::to_string(out.size()) +
                                " neighbours, " + std::to_string(m) + " queries x k = " +
                                std::to_string(k) + " need " + std::to_string(m * k));
  batch_nearest(
      tree, queries, k,
      [&](std::size_t i, std::span<const typename Tree::neighbor_type> row) {
        const auto first = out.begin() + static_cast<std::ptrdiff_t>(i * k);
        std::copy(row.begin(), row.end(), first);
        std::fill(first + static_cast<std::ptrdiff_t>(row.size()),
                  first + static_cast<std::ptrdiff_t>(k), fill);
      },
      options);
}

/// For every key of `queries`, every value within `radius` sorted by distance: query i's are
/// values[offsets[i], offsets[i + 1]). offsets gets queries.size() + 1 entries; both are
/// replaced.
/// Throws: std::invalid_argument (an invalid key or radius) before any output changes;
/// std::bad_alloc.
template <class Tree, std::ranges::random_access_range Keys>
void batch_within(const Tree& tree, const Keys& queries, typename Tree::distance_type radius,
                  std::vector<std::size_t>& offsets,
                  std::vector<typename Tree::neighbor_type>& values, std::size_t threads = 1) {
  using neighbor_type = typename Tree::neighbor_type;
  const std::size_t m = static_cast<std::size_t>(std::ranges::size(queries));
  detail::check_radius(radius);
  detail::check_queries(tree, queries);
  std::vector<std::size_t> counts(m);
  std::vector<std::pair<std::size_t, std::vector<neighbor_type>>> blocks;  // (first query, results)
  std::mutex blocks_lock;
  detail::parallel_chunks(threads, m, detail::batch_grain, [&](std::size_t b, std::size_t e) {
    std::vector<neighbor_type> found, row;
    for (std::size_t i = b; i < e; ++i) {
      tree.within(*(std::ranges::begin(queries) + static_cast<std::ptrdiff_t>(i)), radius, row);
      counts[i] = row.size();
      found.insert(found.end(), row.begin(), row.end());
    }
    const std::lock_guard guard(blocks_lock);
    blocks.emplace_back(b, std::move(found));
  });
  std::sort(blocks.begin(), blocks.end(),
            [](const auto& x, const auto& y) { return x.first < y.first; });
  std::vector<std::size_t> new_offsets(m + 1);
  for (std::size_t i = 0; i < m; ++i) new_offsets[i + 1] = new_offsets[i] + counts[i];
  std::vector<neighbor_type> new_values;
  new_values.reserve(new_offsets[m]);
  for (auto& [first, found] : blocks)
    new_values.insert(new_values.end(), found.begin(), found.end());
  offsets = std::move(new_offsets);
  values = std::move(new_values);
}

}  // namespace cknn
