#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/detail/same_value.hpp -- what `erase(v)` of kd_tree and linear counts as "the same value".
//
// erase removes a stored value with v's stored key and, where T has an operator==, one equal to v;
// without operator== the equal key alone decides. `has_equality` says which: tuples only when
// every element has ==, because the standard tuple's operator== is unconstrained (the concept alone
// would say yes for a tuple holding an Eigen quaternion, whose == does not exist).
//
// Thread contract: pure functions of their arguments.
//
//   static_assert(detail::has_equality<std::tuple<int, double>>::value);
//   if (detail::same_value(stored, wanted)) ...
#include <concepts>
#include <tuple>
#include <type_traits>

namespace cknn::detail {

template <class T>
struct has_equality : std::bool_constant<std::equality_comparable<T>> {};
template <class... E>
struct has_equality<std::tuple<E...>> : std::bool_constant<(has_equality<E>::value && ...)> {};

/// Whether stored value a is the one erase(b) asks for, once their keys are equal.
template <class T>
bool same_value(const T& a, const T& b) {
  if constexpr (has_equality<T>::value)
    return a == b;
  else
    return true;
}

}  // namespace cknn::detail
