#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/neighbor.hpp -- one query result: a stored value and its true distance to the query.
//
// Fields are named (never first/second) and `distance` is the space's metric itself, never a
// squared or otherwise reduced form. Results of every query are sorted by ascending distance.
// Thread contract: a plain value type.
//
//   std::vector<cknn::neighbor<Key, double>> out;
//   tree.nearest(q, 16, out);
//   for (const auto& n : out) use(n.value, n.distance);
namespace cknn {

template <class T, class D>
struct neighbor {
  T value;
  D distance;
};

}  // namespace cknn
