#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/results.hpp -- the result sets shared by kd_tree and linear.
//
// A result set collects candidates by *reduced* distance (see space.hpp) and decides whether a
// node whose reduced lower bound is b can still contribute (`admits(b)`). Ties at the cut-off are
// not searched for: a k-nearest set that is full only takes strictly closer candidates, so that a
// million identical keys cost no more than one. `cap()` is a reduced distance beyond which no
// candidate can enter the set, so a distance may stop accumulating once it exceeds it (see
// `reduced_distance` in space.hpp); `prune_cap()` is the cap for lower bounds, below `cap()` when a
// search is approximate (k_nearest with eps > 0), so that distances stay exact while subtrees
// are pruned early. Radius limits are inclusive (d <= r) and checked on
// the true distance, so the reduced comparison only filters.
// Thread contract: a result set belongs to one query in one thread.
//
//   detail::k_nearest<Space, T> set{space, k, radius, out};
//   set.offer(rd, value);   // for every candidate
//   set.finish();           // out: sorted, true distances
#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "../neighbor.hpp"
#include "scratch.hpp"

namespace cknn::detail {

/// Throws: std::invalid_argument for a NaN or negative radius (+inf is allowed).
template <class Scalar>
void check_radius(Scalar radius) {
  if (!(radius >= 0))
    throw std::invalid_argument("cknn: radius " + std::to_string(radius) +
                                " is invalid (must be >= 0 and not NaN)");
}

/// Throws: std::invalid_argument for a NaN or negative approximation factor eps (+inf is allowed:
/// any k values then do).
template <class Scalar>
void check_eps(Scalar eps) {
  if (!(eps >= 0))
    throw std::invalid_argument("cknn: eps " + std::to_string(eps) +
                                " is invalid (must be >= 0 and not NaN)");
}

/// The reduced threshold for a true radius: large enough that no key within the radius is
/// filtered out by rounding of `reduce`; candidates past the radius are dropped on the true
/// distance afterwards.
template <class Space>
typename Space::scalar reduced_limit(const Space& s, typename Space::scalar radius) {
  using scalar = typename Space::scalar;
  if (std::isinf(radius)) return radius;
  return s.reduce(radius) * (1 + 64 * std::numeric_limits<scalar>::epsilon()) +
         std::numeric_limits<scalar>::denorm_min();
}

/// The single nearest value.
template <class Space, class T>
class nearest_one {
  using scalar = typename Space::scalar;

 public:
  bool admits(scalar bound) const noexcept { return bound < best_; }
  scalar cap() const noexcept { return best_; }
  scalar prune_cap() const noexcept { return best_; }
  void offer(scalar rd, const T& value) {
    if (rd < best_) best_ = rd, value_ = &value;
  }
  std::optional<neighbor<T, scalar>> finish(const Space& s) const {
    if (!value_) return std::nullopt;
    return neighbor<T, scalar>{*value_, s.unreduce(best_)};
  }

 private:
  scalar best_ = std::numeric_limits<scalar>::infinity();
  const T* value_ = nullptr;  // points into a node, which outlives the query
};

/// Up to k nearest values within a radius, gathered in `out` (so that its capacity is reused).
/// For small k, `out` is a max-heap on reduced distance and the cut-off is its top, exact at
/// every step. For k above heap_limit a heap's log k sift per accepted candidate dominates the
/// query, so `out` is instead an unsorted buffer of up to 2k candidates: when it fills, a
/// selection keeps the k nearest and their largest distance becomes the cut-off. That cut-off is
/// never below the current k-th distance (it is the k-th of a subset of what is held), so
/// pruning stays exact; it is only looser between selections. With eps > 0, once k candidates
/// are held a subtree is pruned when (1 + eps) times its true lower bound cannot beat the k-th
/// distance (the threshold `kth_prune_` is the reduced form of kth / (1 + eps)); then the i-th
/// value found is within (1 + eps) of the true i-th distance. With eps = 0 the threshold is the
/// k-th.
template <class Space, class T>
class k_nearest {
  using scalar = typename Space::scalar;
  using entry = neighbor<T, scalar>;

 public:
  /// The largest k kept in a heap.
  static constexpr std::size_t heap_limit = 256;

  k_nearest(const Space& s, std::size_t k, scalar radius, std::vector<entry>& out, scalar eps = 0)
      : space_(s),
        k_(k),
        radius_(radius),
        limit_(reduced_limit(s, radius)),
        eps_(eps),
        buffered_(k > heap_limit),
        out_(out) {
    out_.clear();
  }
  bool admits(scalar bound) const noexcept { return bound <= limit_ && bound < kth_prune_; }
  scalar cap() const noexcept { return std::min(limit_, kth_); }
  scalar prune_cap() const noexcept { return std::min(limit_, kth_prune_); }
  void offer(scalar rd, const T& value) {
    if (!(rd <= limit_ && rd < kth_)) return;
    if (radius_ < std::numeric_limits<scalar>::infinity() && space_.unreduce(rd) > radius_) return;
    if (buffered_) {
      out_.push_back(entry{value, rd});
      if (out_.size() >= 2 * k_) select();
      return;
    }
    if (out_.size() >= k_) {
      replace_top(entry{value, rd});
    } else {
      out_.push_back(entry{value, rd});
      std::push_heap(out_.begin(), out_.end(), by_distance{});
      if (out_.size() < k_) return;
    }
    cut_at(out_.front().distance);
  }
  void finish() {
    if (buffered_) {
      if (out_.size() > k_) select();
      std::sort(out_.begin(), out_.end(), by_distance{});
    } else {
      std::sort_heap(out_.begin(), out_.end(), by_distance{});
    }
    for (auto& e : out_) e.distance = space_.unreduce(e.distance);
  }

 private:
  // A function object, not a function pointer, so that the heap algorithms inline it.
  struct by_distance {
    bool operator()(const entry& a, const entry& b) const noexcept {
      return a.distance < b.distance;
    }
  };
  /// Keeps the k nearest of the buffer (which holds more than k); their largest distance is the
  /// new cut-off.
  void select() {
    std::nth_element(out_.begin(), out_.begin() + static_cast<std::ptrdiff_t>(k_ - 1), out_.end(),
                     by_distance{});
    out_.resize(k_);
    cut_at(out_[k_ - 1].distance);
  }
  /// The k-th distance is now kth (the heap's top, or the k-th of a selection).
  void cut_at(scalar kth) {
    kth_ = kth;
    kth_prune_ = eps_ > 0 ? space_.reduce(space_.unreduce(kth) / (1 + eps_)) : kth;
  }
  /// Replaces the heap's largest entry by e, which is smaller, and sifts it down: one pass where
  /// pop_heap + push_heap take two.
  void replace_top(entry e) {
    const std::size_t n = out_.size();
    std::size_t hole = 0;
    for (;;) {
      std::size_t child = 2 * hole + 1;
      if (child >= n) break;
      if (child + 1 < n && out_[child].distance < out_[child + 1].distance) ++child;
      if (!(e.distance < out_[child].distance)) break;
      out_[hole] = std::move(out_[child]);
      hole = child;
    }
    out_[hole] = std::move(e);
  }
  const Space& space_;
  std::size_t k_;
  scalar radius_;
  scalar limit_;
  scalar eps_;
  bool buffered_;
  // +inf until k candidates are held (heap) or a selection ran (buffer); then the k-th reduced
  // distance, the cut-off for candidates, and what a subtree's bound must beat: the same or, with
  // eps > 0, its approximate threshold reduce(unreduce(kth_) / (1 + eps)).
  scalar kth_ = std::numeric_limits<scalar>::infinity();
  scalar kth_prune_ = std::numeric_limits<scalar>::infinity();
  std::vector<entry>& out_;
};

/// Every value within a radius.
template <class Space, class T>
class within_radius {
  using scalar = typename Space::scalar;
  using entry = neighbor<T, scalar>;

 public:
  within_radius(const Space& s, scalar radius, std::vector<entry>& out)
      : space_(s), radius_(radius), limit_(reduced_limit(s, radius)), out_(out) {
    out_.clear();
  }
  bool admits(scalar bound) const noexcept { return bound <= limit_; }
  scalar cap() const noexcept { return limit_; }
  scalar prune_cap() const noexcept { return limit_; }
  void offer(scalar rd, const T& value) {
    if (!(rd <= limit_)) return;
    const scalar d = space_.unreduce(rd);
    if (d <= radius_) out_.push_back(entry{value, d});
  }
  void finish() {
    std::sort(out_.begin(), out_.end(),
              [](const entry& a, const entry& b) { return a.distance < b.distance; });
  }

 private:
  const Space& space_;
  scalar radius_;
  scalar limit_;
  std::vector<entry>& out_;
};

}  // namespace cknn::detail
