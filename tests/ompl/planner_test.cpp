// SPDX-License-Identifier: BSD-3-Clause
// cknn/ompl.hpp inside OMPL planners: RRT, RRTConnect and RRT* take the adapters through
// setNearestNeighbors<NN>() on SE3StateSpace and RealVectorStateSpace and solve with them, other
// weights included. (Weights unlike the space's make nearest() throw: adapter_test.cpp checks that
// without a planner, because RRT*'s solve leaks the motion it was building when anything throws.)
#include <gtest/gtest.h>
#include <cknn/ompl.hpp>

#include <ompl/base/PlannerStatus.h>
#include <ompl/base/ProblemDefinition.h>
#include <ompl/base/ScopedState.h>
#include <ompl/base/SpaceInformation.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/base/spaces/SE3StateSpace.h>
#include <ompl/base/terminationconditions/IterationTerminationCondition.h>
#include <ompl/geometric/PathGeometric.h>
#include <ompl/geometric/planners/rrt/RRT.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <ompl/util/Console.h>

#include <cstddef>
#include <memory>

namespace {

namespace ob = ompl::base;
namespace og = ompl::geometric;

struct problem {
  ob::SpaceInformationPtr si;
  ob::ProblemDefinitionPtr pdef;
};

/// A point in [-1, 1]^3 that must go around a wall x in [-0.1, 0.1], y < 0.5.
bool outside_wall(double x, double y) { return !(x > -0.1 && x < 0.1 && y < 0.5); }

problem make_problem(const ob::StateSpacePtr& space, const ob::StateValidityCheckerFn& valid) {
  auto si = std::make_shared<ob::SpaceInformation>(space);
  si->setStateValidityChecker(valid);
  si->setup();
  ob::ScopedState<> start(space);
  start.random();  // SE(3): a random rotation, the same at the goal
  for (int i = 0; i < 3; ++i) start[static_cast<unsigned>(i)] = 0;
  ob::ScopedState<> goal = start;
  start[0] = -0.8, start[1] = -0.8;  // the first three coordinates are the position in both spaces
  goal[0] = 0.8, goal[1] = -0.8;
  auto pdef = std::make_shared<ob::ProblemDefinition>(si);
  pdef->setStartAndGoalStates(start, goal, 0.05);
  return {si, pdef};
}

problem se3_problem(double rotation_weight = 1.0) {
  auto space = std::make_shared<ob::SE3StateSpace>();
  ob::RealVectorBounds bounds(3);
  bounds.setLow(-1), bounds.setHigh(1);
  space->setBounds(bounds);
  space->setSubspaceWeight(1, rotation_weight);
  return make_problem(space, [](const ob::State* s) {
    const auto* p = s->as<ob::SE3StateSpace::StateType>();
    return outside_wall(p->getX(), p->getY());
  });
}

problem real_vector_problem() {
  auto space = std::make_shared<ob::RealVectorStateSpace>(3);
  space->setBounds(-1, 1);
  return make_problem(space, [](const ob::State* s) {
    const double* v = s->as<ob::RealVectorStateSpace::StateType>()->values;
    return outside_wall(v[0], v[1]);
  });
}

/// Elements added through NN adapters made by counted<NN>::nn, to prove the planner used them.
std::size_t added = 0;
template <template <class> class NN>
struct counted {
  template <class T>
  struct nn : NN<T> {
    void add(const T& e) override {
      ++added;
      NN<T>::add(e);
    }
  };
};

/// Solves p with a Planner that uses NN; RRT and RRTConnect stop at their first solution.
template <class Planner, template <class> class NN>
ob::PlannerStatus plan(const problem& p) {
  auto planner = std::make_shared<Planner>(p.si);
  planner->template setNearestNeighbors<NN>();
  planner->setProblemDefinition(p.pdef);
  ob::IterationTerminationCondition budget(3000);
  return planner->solve(budget);
}

template <class Planner, template <class> class NN>
void expect_solves(const problem& p) {
  added = 0;
  EXPECT_EQ((plan<Planner, counted<NN>::template nn>(p)), ob::PlannerStatus::EXACT_SOLUTION);
  EXPECT_GT(added, 1u) << "the planner did not add through the adapter";
  ASSERT_TRUE(p.pdef->hasExactSolution());
  EXPECT_TRUE(p.pdef->getSolutionPath()->as<og::PathGeometric>()->check());
}

class quiet_ompl : public ::testing::Test {
 protected:
  quiet_ompl() { ompl::msg::setLogLevel(ompl::msg::LOG_WARN); }
};
using ompl_planners = quiet_ompl;

TEST_F(ompl_planners, rrt_solves_on_se3) {
  expect_solves<og::RRT, cknn::ompl::se3_nearest_neighbors>(se3_problem());
}
TEST_F(ompl_planners, rrt_connect_solves_on_se3) {
  expect_solves<og::RRTConnect, cknn::ompl::se3_nearest_neighbors>(se3_problem());
}
TEST_F(ompl_planners, rrt_star_solves_on_se3) {
  expect_solves<og::RRTstar, cknn::ompl::se3_nearest_neighbors>(se3_problem());
}
TEST_F(ompl_planners, rrt_solves_on_real_vector) {
  expect_solves<og::RRT, cknn::ompl::real_vector<3>::nearest_neighbors>(real_vector_problem());
}
TEST_F(ompl_planners, rrt_connect_solves_on_real_vector) {
  expect_solves<og::RRTConnect, cknn::ompl::real_vector<3>::nearest_neighbors>(
      real_vector_problem());
}
TEST_F(ompl_planners, rrt_star_solves_on_real_vector) {
  expect_solves<og::RRTstar, cknn::ompl::real_vector<3>::nearest_neighbors>(real_vector_problem());
}

/// The recipe of cknn/ompl.hpp for other weights: a subclass that passes them on.
template <class T>
struct heavy_rotation_nn : cknn::ompl::se3_nearest_neighbors<T> {
  heavy_rotation_nn() : cknn::ompl::se3_nearest_neighbors<T>(1.0, 100.0) {}
};

TEST_F(ompl_planners, weights_set_in_a_subclass_and_on_the_space_work_together) {
  // RRTConnect: with rotations weighing 100, RRT* needs far more iterations to reach the goal.
  const problem p = se3_problem(100.0);
  EXPECT_EQ((plan<og::RRTConnect, heavy_rotation_nn>(p)), ob::PlannerStatus::EXACT_SOLUTION);
}

}  // namespace
