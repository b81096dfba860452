# SPDX-License-Identifier: BSD-3-Clause
find_package(CLI11 REQUIRED CONFIG)          # Debian: libcli11-dev
find_package(nlohmann_json REQUIRED CONFIG)  # Debian: nlohmann-json3-dev

add_executable(cknn-plan main.cpp ompl_log.cpp)
target_link_libraries(cknn-plan PRIVATE cknn::planner cknn_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(cknn-plan PRIVATE CKNN_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/plot_plan.py"
                                             CKNN_VERSION="${PROJECT_VERSION}")
install(TARGETS cknn-plan)

# --nn lockfree: the paper's point-per-node lock-free kd-tree from baselines/, plugged into the
# planner from here (the planner library does not depend on baselines/), when its header is in the
# tree and compiles with this compiler.
set(cknn_lockfree_header ${PROJECT_SOURCE_DIR}/baselines/lockfree_kd_tree.hpp)
if(EXISTS ${cknn_lockfree_header})
  include(CheckCXXSourceCompiles)
  set(CMAKE_REQUIRED_INCLUDES ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/baselines)
  set(CMAKE_REQUIRED_LIBRARIES Eigen3::Eigen)
  set(CMAKE_REQUIRED_FLAGS -std=c++20)
  set(CMAKE_REQUIRED_QUIET ON)
  check_cxx_source_compiles([[
    #include <cknn/cknn.hpp>
    #include <lockfree_kd_tree.hpp>
    int main() {
      cknn_baselines::lockfree_kd_tree<cknn::se3<>::key_type, cknn::se3<>> t{{1.0, 100.0}};
      t.insert({Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity()});
      std::vector<cknn::neighbor<cknn::se3<>::key_type, double>> out;
      t.nearest({Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity()}, 2, out);
      t.within({Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity()}, 1.0, out);
      return t.nearest({Eigen::Vector3d::Zero(), Eigen::Quaterniond::Identity()}) ? 0 : 1;
    }]] CKNN_PLAN_LOCKFREE_COMPILES)
  unset(CMAKE_REQUIRED_INCLUDES)
  unset(CMAKE_REQUIRED_LIBRARIES)
  unset(CMAKE_REQUIRED_FLAGS)
  unset(CMAKE_REQUIRED_QUIET)
  if(CKNN_PLAN_LOCKFREE_COMPILES)
    target_sources(cknn-plan PRIVATE nn_lockfree.cpp)
    target_compile_definitions(cknn-plan PRIVATE CKNN_PLAN_HAVE_LOCKFREE=1)
    # SYSTEM: the baseline's own warnings do not stop cknn's -Werror build.
    target_include_directories(cknn-plan SYSTEM PRIVATE ${PROJECT_SOURCE_DIR}/baselines)
    # GCC 12 reports a false -Warray-bounds inside std::sort of the header's 4-child array.
    set_source_files_properties(nn_lockfree.cpp PROPERTIES COMPILE_OPTIONS -Wno-array-bounds)
  else()
    message(STATUS "cknn-plan: baselines/lockfree_kd_tree.hpp does not compile here; --nn lockfree left out")
  endif()
endif()


if(CKNN_BUILD_TESTS)
  # cli_test(NAME EXPECT_RC EXPECT_TEXT ARGS...): cknn-plan's exit status and messages.
  function(cli_test name rc text)
    string(REPLACE ";" "|" args "${ARGN}")  # the script splits at |
    add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -DPLAN=$<TARGET_FILE:cknn-plan> "-DARGS=${args}"
             -DEXPECT_RC=${rc} "-DEXPECT_TEXT=${text}" -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.cmake)
    set_tests_properties(${name} PROPERTIES LABELS planner TIMEOUT 120)
  endfunction()
  set(out ${CMAKE_CURRENT_BINARY_DIR}/cli_test_out)
  cli_test(cli_missing_scene_file 2 "/no/such/scene.cfg: problem file does not exist"
           --scene /no/such/scene.cfg --out ${out})
  cli_test(cli_help 0 "--samples" --help)
  cli_test(cli_bad_number 2 "--time: expects a number, got 'soon'" --time soon --out ${out})
  cli_test(cli_negative_time 2 "--time: must be positive, got -1" --time -1 --out ${out})
  cli_test(cli_bad_fraction 2 "--range: must be in (0, 1], got 0" --range 0 --out ${out})
  cli_test(cli_bad_count 2 "Could not convert: --samples = many" --samples many --out ${out})
  cli_test(cli_bad_threads 2 "--threads: Value 0 not in range 1 to 1024" --threads 0 --out ${out})
  cli_test(cli_unknown_option 2 "The following argument was not expected: --fast" --fast --out ${out})
  cli_test(cli_unknown_structure 2 "--nn: kdforest not in {cknn," --nn kdforest --out ${out})
  cli_test(cli_plans_the_builtin_scene 0 "outputs in" --threads 2 --time 90 --stop-on-solution --seed 1 --no-plot --quiet --out ${out})
  cli_test(cli_simplifies 0 "simplified in" --threads 2 --time 90 --stop-on-solution --seed 1 --simplify --no-certify --no-plot --quiet --out ${out})
endif()

# OMPL's own RRT* on the same problem and checker: the baseline of scripts/compare_ompl.sh.
add_executable(cknn-plan-ompl ompl_baseline.cpp)
target_link_libraries(cknn-plan-ompl PRIVATE cknn::planner cknn_ompl cknn_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
if(CKNN_BUILD_TESTS)
  # Paired mode: fed cknn-plan's samples and motion checks, OMPL's RRT* grows cknn-plan's tree
  # (seed 6 solves the built-in office at 9,047 samples; with OMPL's own motion checks the trees
  # differ there, 3,695 against 3,683 nodes, so both options are needed to pass).
  add_test(NAME cli_ompl_paired_grows_the_same_tree
           COMMAND ${CMAKE_COMMAND} -DPLAN=$<TARGET_FILE:cknn-plan> -DOMPL=$<TARGET_FILE:cknn-plan-ompl>
                   -DOUT=${CMAKE_CURRENT_BINARY_DIR}/paired_test_out -DSEED=6 -DSAMPLES=30000
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/paired_test.cmake)
  set_tests_properties(cli_ompl_paired_grows_the_same_tree PROPERTIES LABELS planner TIMEOUT 300)
endif()
