// SPDX-License-Identifier: BSD-3-Clause
#include <cknn/cknn.hpp>
#include <cstdio>
#include <random>
#include <thread>

using pose = std::tuple<Eigen::Vector3d, Eigen::Quaterniond>;

int main() {
  cknn::kd_tree<pose, cknn::se3<>> tree{{1.0, 100.0}};  // position and rotation weights
  const pose home{Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity()};
  tree.insert(home);  // every query below finds something
  auto fill = [&](unsigned seed) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> g;
    for (int i = 0; i < 10000; ++i)
      tree.insert({Eigen::Vector3d(g(rng), g(rng), g(rng)),
                   Eigen::Quaterniond(g(rng), g(rng), g(rng), g(rng)).normalized()});
  };
  std::vector<cknn::neighbor<pose, double>> out;
  {
    std::jthread a(fill, 1u), b(fill, 2u);
    while (tree.size() < 20001) tree.nearest(home, 16, out);  // beside the inserts
  }
  tree.nearest(home, 16, out);
  std::printf("%zu values; 16th nearest to home at %.3f\n", tree.size(), out.back().distance);
}
