// SPDX-License-Identifier: BSD-3-Clause
#include <ompl/base/ScopedState.h>
#include <ompl/base/spaces/SE3StateSpace.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTstar.h>
#include <cknn/ompl.hpp>
#include <cstdio>
#include <memory>

template <class T>
struct my_nn : cknn::ompl::se3_nearest_neighbors<T> {
  my_nn() : cknn::ompl::se3_nearest_neighbors<T>(1.0, 100.0) {}  // position, rotation
};

int main() {
  auto space = std::make_shared<ompl::base::SE3StateSpace>();
  ompl::base::RealVectorBounds bounds(3);
  bounds.setLow(0.0);
  bounds.setHigh(10.0);
  space->setBounds(bounds);
  space->setSubspaceWeight(1, 100.0);  // the same rotation weight as my_nn's
  ompl::geometric::SimpleSetup setup(space);
  setup.setStateValidityChecker([](const ompl::base::State*) { return true; });
  ompl::base::ScopedState<ompl::base::SE3StateSpace> start(space), goal(space);
  start->setXYZ(1, 1, 1);
  start->rotation().setIdentity();
  goal->setXYZ(9, 9, 9);
  goal->rotation().setIdentity();
  setup.setStartAndGoalStates(start, goal);
  auto planner = std::make_shared<ompl::geometric::RRTstar>(setup.getSpaceInformation());
  planner->setNearestNeighbors<my_nn>();
  setup.setPlanner(planner);
  const bool solved = bool(setup.solve(0.2));
  std::printf("solved: %s\n", solved ? "yes" : "no");
  return solved ? 0 : 1;
}
