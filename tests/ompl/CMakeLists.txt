# SPDX-License-Identifier: BSD-3-Clause
# The OMPL adapter (include/cknn/ompl.hpp): its tests and the RRT* example. Added by the top-level
# CMakeLists.txt when find_package(ompl) succeeds and CKNN_BUILD_TESTS is on.
find_package(GTest REQUIRED)
include(GoogleTest)

# OMPL's config file (Debian's libompl-dev 1.5) defines variables, not a target, and lists Boost
# libraries that only Boost's -dev packages install; libompl.so names its own dependencies, so it is
# all we link. Of its include directories only OMPL's own is used, as SYSTEM: the rest are
# /usr/include (as -isystem it breaks libstdc++'s #include_next) and Eigen (from cknn::cknn).
find_library(CKNN_OMPL_LIBRARY NAMES ompl HINTS ${OMPL_LIBRARY_DIR} REQUIRED)
add_library(cknn_ompl_deps INTERFACE)
target_include_directories(cknn_ompl_deps SYSTEM INTERFACE ${OMPL_INCLUDE_DIR})
target_link_libraries(cknn_ompl_deps INTERFACE cknn::cknn ${CKNN_OMPL_LIBRARY})

add_executable(ompl_adapter_test adapter_test.cpp planner_test.cpp)
target_link_libraries(ompl_adapter_test PRIVATE cknn_ompl_deps cknn_warnings GTest::gtest GTest::gtest_main)
gtest_discover_tests(ompl_adapter_test DISCOVERY_TIMEOUT 60 PROPERTIES LABELS ompl)

# RRT* on SE(3), once with cknn and once with OMPL's default structure, same seed and budget.
add_executable(cknn-ompl-example ${PROJECT_SOURCE_DIR}/examples/ompl_adapter_vs_gnat.cpp)
target_link_libraries(cknn-ompl-example PRIVATE cknn_ompl_deps cknn_warnings)
add_test(NAME ompl_adapter_vs_gnat_example COMMAND cknn-ompl-example --iterations 3000)
set_tests_properties(ompl_adapter_vs_gnat_example PROPERTIES LABELS ompl TIMEOUT 300)
