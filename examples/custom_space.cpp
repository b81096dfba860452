// SPDX-License-Identifier: BSD-3-Clause
// examples/custom_space.cpp -- a kd_tree over a space the user wrote (examples/joint_space.hpp):
// the configurations of a three-joint planar arm, inserted from four threads while a fifth
// queries, then every answer checked against brute force (cknn::linear). Exit status 1 on a
// mismatch.
#include <cknn/cknn.hpp>

#include <array>
#include <cstdio>
#include <numbers>
#include <random>
#include <thread>
#include <vector>

#include "joint_space.hpp"

int main() {
  using pose = std::array<double, 3>;
  const arm::joint_space<3> space{{2.0, 1.0, 0.5}};  // the shoulder weighs most
  cknn::kd_tree<pose, arm::joint_space<3>> tree{space};
  cknn::linear<pose, arm::joint_space<3>, std::identity, cknn::single_thread> oracle{space};

  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> angle(-std::numbers::pi, std::numbers::pi);
  std::vector<pose> poses(20000);
  for (auto& p : poses) p = {angle(rng), angle(rng), angle(rng)};

  // Four writers insert a quarter each while a reader queries the growing tree.
  std::vector<std::thread> writers;
  for (std::size_t t = 0; t < 4; ++t)
    writers.emplace_back([&, t] {
      for (std::size_t i = t; i < poses.size(); i += 4) tree.insert(poses[i]);
    });
  std::size_t answered = 0;
  std::thread reader([&] {
    for (std::size_t i = 0; i < 2000; ++i) answered += tree.nearest(poses[i % 100]).has_value();
  });
  for (auto& w : writers) w.join();
  reader.join();
  for (const auto& p : poses) oracle.insert(p);

  std::size_t mismatches = 0;
  std::vector<cknn::neighbor<pose, double>> got, want;
  for (std::size_t i = 0; i < 200; ++i) {
    const pose q{angle(rng), angle(rng), angle(rng)};
    tree.nearest(q, 8, got);
    oracle.nearest(q, 8, want);
    for (std::size_t j = 0; j < want.size(); ++j)
      mismatches += j >= got.size() || got[j].distance != want[j].distance;
  }
  const auto best = tree.nearest({3.1, -3.1, 0.0});
  std::printf(
      "%zu poses, %zu answers during the inserts; nearest to (3.1, -3.1, 0): "
      "(%.3f, %.3f, %.3f) at %.4f; %zu mismatches against brute force\n",
      tree.size(), answered, best->value[0], best->value[1], best->value[2], best->distance,
      mismatches);
  return mismatches == 0 ? 0 : 1;
}
