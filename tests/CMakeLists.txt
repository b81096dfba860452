# SPDX-License-Identifier: BSD-3-Clause
find_package(GTest REQUIRED)
include(GoogleTest)

# cknn_test(NAME SOURCES...): one GoogleTest executable, registered with ctest.
function(cknn_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE cknn::cknn cknn_warnings GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/examples)
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS core)
endfunction()

cknn_test(spaces_test spaces_test.cpp)
# Every space under every policy against brute force (one source per policy, so they compile in
# parallel), and the properties beyond it.
cknn_test(kd_tree_test kd_tree_test.cpp kd_tree_concurrent_test.cpp kd_tree_locked_test.cpp
          kd_tree_single_thread_test.cpp)
cknn_test(bad_input_test bad_input_test.cpp)
cknn_test(linear_test linear_test.cpp)
cknn_test(concurrency_test concurrency_test.cpp)
cknn_test(stress_test stress_test.cpp)
cknn_test(edges_test edges_test.cpp)
cknn_test(bulk_insert_test bulk_insert_test.cpp)
cknn_test(batch_test batch_test.cpp)
cknn_test(approx_test approx_test.cpp)
cknn_test(alloc_failure_test alloc_failure_test.cpp)  # replaces the global operator new
cknn_test(churn_test churn_test.cpp)
cknn_test(rebuild_depth_test rebuild_depth_test.cpp)
cknn_test(reclaim_test reclaim_test.cpp)
cknn_test(serialize_test serialize_test.cpp)
cknn_test(linearizability_test linearizability_test.cpp)

# The operation fuzzer (tests/fuzz/): its checks replayed on the seed corpus and on every input
# it ever failed on, in any build and with any compiler; the libFuzzer binary itself (clang only)
# with -DCKNN_BUILD_FUZZ=ON, built and run by scripts/fuzz.sh.
set(cknn_fuzz_sources fuzz/entry.cpp fuzz/spaces_lp.cpp fuzz/spaces_lp2.cpp fuzz/spaces_dyn_so2.cpp
    fuzz/spaces_so3_se2.cpp fuzz/spaces_se3.cpp)
add_executable(fuzz_ops_replay fuzz/replay.cpp ${cknn_fuzz_sources})
target_link_libraries(fuzz_ops_replay PRIVATE cknn::cknn cknn_warnings)
add_test(NAME fuzz_ops_replay
  COMMAND fuzz_ops_replay ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/corpus ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/regressions)
set_tests_properties(fuzz_ops_replay PROPERTIES LABELS core TIMEOUT 300)
# The saved-tree fuzzer (tests/fuzz/load_entry.cpp): cknn::load on arbitrary bytes, replayed on
# its seeds (valid saved trees) and regressions the same way.
add_executable(fuzz_load_replay fuzz/replay.cpp fuzz/load_entry.cpp)
target_link_libraries(fuzz_load_replay PRIVATE cknn::cknn cknn_warnings)
add_test(NAME fuzz_load_replay
  COMMAND fuzz_load_replay ${CMAKE_CURRENT_SOURCE_DIR}/fuzz/load_corpus)
set_tests_properties(fuzz_load_replay PROPERTIES LABELS core TIMEOUT 300)
option(CKNN_BUILD_FUZZ "Build the libFuzzer targets fuzz_ops and fuzz_load (needs clang)" OFF)
if(CKNN_BUILD_FUZZ)
  add_executable(fuzz_ops ${cknn_fuzz_sources})
  add_executable(fuzz_load fuzz/load_entry.cpp)
  foreach(target fuzz_ops fuzz_load)
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all)
    target_link_options(${target} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_link_libraries(${target} PRIVATE cknn::cknn cknn_warnings)
  endforeach()
endif()

# The Relacy model (tests/model/): the tree's own algorithms under Relacy's race detector, where
# Relacy's headers are found (CKNN_RELACY_DIR, by default ../shared/peers/relacy beside the
# checkout). Not under the sanitizers: Relacy runs its threads as fibers on one thread.
set(CKNN_RELACY_DIR "${PROJECT_SOURCE_DIR}/../shared/peers/relacy" CACHE PATH
    "Relacy's source (holding relacy/relacy.hpp)")
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
  message(STATUS "cknn: the Relacy model is not built under a sanitizer")
elseif(EXISTS "${CKNN_RELACY_DIR}/relacy/relacy.hpp")
  add_executable(cknn_model model/tree_model.cpp)
  target_link_libraries(cknn_model PRIVATE cknn::cknn cknn_warnings)
  target_include_directories(cknn_model SYSTEM PRIVATE ${CKNN_RELACY_DIR})
  add_test(NAME relacy_model COMMAND cknn_model 20000)
  set_tests_properties(relacy_model PROPERTIES LABELS model TIMEOUT 900)
else()
  message(STATUS "cknn: Relacy not found at ${CKNN_RELACY_DIR}: relacy_model is skipped")
  add_test(NAME relacy_model COMMAND ${CMAKE_COMMAND} -E echo
           "SKIPPED: Relacy not found at ${CKNN_RELACY_DIR} (set CKNN_RELACY_DIR)")
  set_tests_properties(relacy_model PROPERTIES LABELS model)
endif()

# A consumer built against an installed copy: proves install(EXPORT) + find_package(cknn) work.
add_test(NAME install_consumer
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
          -DGENERATOR=${CMAKE_GENERATOR} -DCXX=${CMAKE_CXX_COMPILER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
set_tests_properties(install_consumer PROPERTIES LABELS core TIMEOUT 300)

# The Debian package (cpack -G DEB): unpacked into a temporary root, used by a consumer through
# find_package(cknn) and pkg-config, then removed. Needs dpkg-deb and pkg-config.
find_program(CKNN_DPKG_DEB dpkg-deb)
find_program(CKNN_PKG_CONFIG pkg-config)
if(CKNN_DPKG_DEB AND CKNN_PKG_CONFIG)
  add_test(NAME package_consumer
    COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/package_consumer
            -DGENERATOR=${CMAKE_GENERATOR} -DCXX=${CMAKE_CXX_COMPILER} -DCPACK=${CMAKE_CPACK_COMMAND}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/package.cmake)
  set_tests_properties(package_consumer PROPERTIES LABELS core TIMEOUT 300)
endif()
