#pragma once
// SPDX-License-Identifier: BSD-3-Clause
// nn_lockfree.hpp -- cknn-plan's --nn lockfree (nn_lockfree.cpp), built when the baseline header
// compiles here (CKNN_PLAN_HAVE_LOCKFREE).
#include <cknn/planner/nn_index.hpp>
#include <memory>

namespace cknn::planner {

std::unique_ptr<nn_index> make_lockfree_index(metric_weights w);

}  // namespace cknn::planner
