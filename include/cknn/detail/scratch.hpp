#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/scratch.hpp -- a per-call buffer of scalars: on the stack when small.
//
// Queries and inserts encode keys into a few scalars; a space of run-time dimension may need
// more than fit on the stack, so the buffer falls back to the heap beyond `Inline` elements.
// Thread contract: a scratch belongs to one call in one thread.
//
//   detail::scratch<double> q(space.dimension());
//   space.encode(key, q.data());
#include <cstddef>
#include <memory>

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

}  // namespace cknn::detail
