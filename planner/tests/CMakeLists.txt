# SPDX-License-Identifier: BSD-3-Clause
find_package(GTest REQUIRED)
include(GoogleTest)

# The OMPL.app scenes, when the shared data folder sits beside the repository.
set(CKNN_OMPLAPP_DIR "${PROJECT_SOURCE_DIR}/../shared/scenarios/omplapp")

function(cknn_planner_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE cknn::planner cknn_warnings GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE CKNN_OMPLAPP_DIR="${CKNN_OMPLAPP_DIR}")
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS planner TIMEOUT 120)
endfunction()

cknn_planner_test(planner_scene_test scene_test.cpp)
cknn_planner_test(planner_collision_test collision_test.cpp)
cknn_planner_test(planner_prrt_star_test prrt_star_test.cpp)
cknn_planner_test(planner_convergence_test convergence_test.cpp)
cknn_planner_test(planner_simplify_test simplify_test.cpp)
