// SPDX-License-Identifier: BSD-3-Clause
#include <cknn/cknn.hpp>
#include <cstdio>

int main() {
  cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
  for (int i = 0; i < 1000; ++i) tree.insert(Eigen::Vector3d::Random());
  auto best = tree.nearest(Eigen::Vector3d(0.1, 0.2, 0.3));  // std::optional<neighbor>
  std::printf("nearest at distance %g\n", best->distance);
}
