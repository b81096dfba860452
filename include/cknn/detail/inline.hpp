#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/inline.hpp -- CKNN_ALWAYS_INLINE, for the few small steps of the hot paths that
// the compiler would otherwise keep as calls.
//
// It changes no behaviour, only where the code is emitted.
//
//   CKNN_ALWAYS_INLINE void step() noexcept;
#if defined(__GNUC__) || defined(__clang__)
#define CKNN_ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define CKNN_ALWAYS_INLINE inline
#endif
