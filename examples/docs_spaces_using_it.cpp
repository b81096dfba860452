// SPDX-License-Identifier: BSD-3-Clause
#include <cknn/cknn.hpp>
#include <cstdio>
#include "joint_space.hpp"

int main() {
  arm::joint_space<3> space{{2.0, 1.0, 0.5}};
  cknn::kd_tree<std::array<double, 3>, arm::joint_space<3>> tree{space};
  tree.insert({0.1, -2.0, 3.0});
  auto best = tree.nearest({0.0, -2.1, -3.1});  // joint 3 wraps: 0.18 rad away
  std::printf("distance %.4f\n", best->distance);
}
