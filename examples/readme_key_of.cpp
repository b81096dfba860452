// SPDX-License-Identifier: BSD-3-Clause
#include <cknn/cknn.hpp>
#include <cstdio>
#include <deque>

struct node {  // a planner's tree node, carrying its key
  Eigen::Vector3d state;
  double cost;
};
struct state_of {  // KeyOf: a stored value's key
  const Eigen::Vector3d& operator()(const node* n) const { return n->state; }
};

int main() {
  std::deque<node> nodes{{{0, 0, 0}, 0.0}, {{1, 0, 0}, 1.0}};  // the tree stores pointers
  cknn::kd_tree<const node*, cknn::l2<3>, state_of> tree;
  for (const node& n : nodes) tree.insert(&n);
  auto near = tree.nearest(Eigen::Vector3d(0.9, 0.2, 0));
  std::printf("nearest node: cost %g at %.3f\n", near->value->cost, near->distance);
}
