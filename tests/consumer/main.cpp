// SPDX-License-Identifier: BSD-3-Clause
// Built against an installed cknn through find_package(cknn): nearest of (1, 1, 1) among three
// points.
#include <cknn/cknn.hpp>

int main() {
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
  tree.insert({0, 0, 0});
  tree.insert({1, 1, 0});
  tree.insert({5, 5, 5});
  const auto n = tree.nearest({1, 1, 1});
  return n && n->distance == 1.0 && n->value == Eigen::Vector3d(1, 1, 0) ? 0 : 1;
}
