#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/scratch.hpp -- per-call buffers: on the stack when small.
//
// Queries and inserts encode keys into a few scalars; a space of run-time dimension may need
// more than fit on the stack, so `scratch` falls back to the heap beyond `Inline` elements.
// `stack_vector` is a growable sequence (an insert's root-to-leaf path) that stays on the stack
// up to `Inline` elements. Thread contract: a buffer belongs to one call in one thread.
//
//   detail::scratch<double> q(space.dimension());
//   space.encode(key, q.data());
#include <array>
#include <cstddef>
#include <memory>
#include <span>
#include <vector>

namespace cknn::detail {

/// Scratch of n elements: on the stack up to Inline, on the heap beyond (large dynamic spaces).
template <class Scalar, std::size_t Inline = 64>
class scratch {
 public:
  explicit scratch(std::size_t n) : heap_(n > Inline ? std::make_unique<Scalar[]>(n) : nullptr) {}
  Scalar* data() noexcept { return heap_ ? heap_.get() : local_; }

 private:
  Scalar local_[Inline];
  std::unique_ptr<Scalar[]> heap_;
};

/// A sequence of trivially copyable T, on the stack up to Inline elements and then on the heap.
template <class T, std::size_t Inline>
class stack_vector {
 public:
  stack_vector() = default;
  stack_vector(const stack_vector&) = delete;
  stack_vector& operator=(const stack_vector&) = delete;

  /// Appends x; may throw std::bad_alloc once beyond Inline elements.
  void push_back(T x) {
    if (size_ < Inline) {
      local_[size_++] = x;
      return;
    }
    if (heap_.empty()) heap_.assign(local_.begin(), local_.end());
    heap_.push_back(x);
    ++size_;
  }
  void clear() noexcept { size_ = 0, heap_.clear(); }
  std::size_t size() const noexcept { return size_; }
  std::span<const T> view() const noexcept {
    return {heap_.empty() ? local_.data() : heap_.data(), size_};
  }

 private:
  std::array<T, Inline> local_;  // elements [0, min(size_, Inline)) while heap_ is empty
  std::vector<T> heap_;          // every element once size_ passed Inline
  std::size_t size_ = 0;
};

}  // namespace cknn::detail
