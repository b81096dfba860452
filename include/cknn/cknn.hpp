#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// cknn/cknn.hpp -- the umbrella header: every space, the kd_tree and the brute-force linear.
//
// cknn is exact nearest-neighbour search over the spaces robots move in (R^n under L1, L2, Linf,
// Lp; SO(2); SO(3); SE(2); SE(3); weighted products), in a kd-tree that many threads insert into
// and query at once. See kd_tree.hpp for the thread contract.
//
//   #include <cknn/cknn.hpp>
//   cknn::kd_tree<Eigen::Vector3d, cknn::l2<3>> tree;
//   tree.insert({1, 2, 3}); auto n = tree.nearest({1, 2, 2.5});
#include "batch.hpp"
#include "cartesian.hpp"
#include "inspect.hpp"
#include "kd_tree.hpp"
#include "linear.hpp"
#include "lp.hpp"
#include "lp_norm.hpp"
#include "neighbor.hpp"
#include "policy.hpp"
#include "serialize.hpp"
#include "so2.hpp"
#include "so3.hpp"
#include "space.hpp"
#include "torus.hpp"
