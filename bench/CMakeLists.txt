# SPDX-License-Identifier: BSD-3-Clause
# cknn-bench: the paper's comparisons against real peers (see docs/performance.md and docs/reports/benchmarks-2026-12-21.md).
# Peers come from Debian: OMPL (libompl-dev), nanoflann (libnanoflann-dev), FLANN (libflann-dev,
# used header-only; its serialisation code needs liblz4).
find_package(ompl CONFIG REQUIRED)
find_package(nanoflann CONFIG REQUIRED)
find_path(CKNN_BENCH_FLANN_INCLUDE flann/flann.hpp REQUIRED)
find_library(CKNN_BENCH_LZ4 lz4 REQUIRED)
find_package(CLI11 CONFIG REQUIRED)  # the command line (libcli11-dev)

# A benchmark is only meaningful optimised: without a build type, build this target as Release.
if(NOT CMAKE_CONFIGURATION_TYPES AND NOT CMAKE_BUILD_TYPE)
  set(cknn_bench_default_opt -O3 -DNDEBUG)
endif()
string(TOUPPER "${CMAKE_BUILD_TYPE}" cknn_bench_bt)
string(STRIP "${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${cknn_bench_bt}} ${cknn_bench_default_opt}" cknn_bench_flags)
if(cknn_bench_bt STREQUAL "DEBUG")
  message(WARNING "cknn-bench is built with CMAKE_BUILD_TYPE=Debug: its timings will not mean much")
endif()

# OMPL lists /usr/include among its include directories; as a SYSTEM directory that would break
# libstdc++'s #include_next, so keep only OMPL's own.
set(cknn_bench_ompl_includes ${OMPL_INCLUDE_DIRS})
list(FILTER cknn_bench_ompl_includes EXCLUDE REGEX "^/usr/include/?$")
# OMPL_LIBRARIES also names Boost's and ODE's development libraries, which the bench does not use
# (and Debian may not have installed); libompl itself, the first entry, is all it links.
list(GET OMPL_LIBRARIES 0 cknn_bench_ompl_library)

# nigh, the paper authors' implementation of the tree, is not packaged by Debian: it is a peer
# when its source is found (CKNN_NIGH_DIR, by default ../shared/peers/nigh beside the checkout),
# and left out, with a message, when it is not.
set(CKNN_NIGH_DIR "${PROJECT_SOURCE_DIR}/../shared/peers/nigh" CACHE PATH "nigh's source (holding src/nigh/)")
if(EXISTS "${CKNN_NIGH_DIR}/src/nigh/kdtree_batch.hpp")
  set(cknn_bench_nigh ON)
  message(STATUS "cknn-bench: nigh found in ${CKNN_NIGH_DIR}: nigh-concurrent, nigh-locked, nigh-nothreadsafety")
else()
  set(cknn_bench_nigh OFF)
  message(STATUS "cknn-bench: nigh not found in ${CKNN_NIGH_DIR} (set CKNN_NIGH_DIR): its rows are left out")
endif()

add_executable(cknn-bench main.cpp report.cpp bench_r3.cpp bench_so3.cpp bench_se3.cpp churn.cpp)
if(cknn_bench_nigh)
  # SYSTEM: nigh's headers trip -Wuninitialized and friends; its warnings are not ours.
  target_include_directories(cknn-bench SYSTEM PRIVATE "${CKNN_NIGH_DIR}/src")
  target_compile_definitions(cknn-bench PRIVATE CKNN_BENCH_HAVE_NIGH=1)
  # Inlined into these units, nigh's traversals copy an Eigen matrix member before writing it;
  # GCC reports that inside Eigen's headers, where no SYSTEM include or pragma of ours reaches.
  set_source_files_properties(bench_r3.cpp bench_so3.cpp bench_se3.cpp PROPERTIES
    COMPILE_OPTIONS "-Wno-uninitialized;-Wno-maybe-uninitialized")
endif()
target_include_directories(cknn-bench PRIVATE ${PROJECT_SOURCE_DIR}/baselines)
target_include_directories(cknn-bench SYSTEM PRIVATE ${cknn_bench_ompl_includes})
if(NOT CKNN_BENCH_FLANN_INCLUDE MATCHES "^/usr/include/?$")
  target_include_directories(cknn-bench SYSTEM PRIVATE ${CKNN_BENCH_FLANN_INCLUDE})
endif()
target_link_libraries(cknn-bench PRIVATE cknn::cknn cknn_warnings nanoflann::nanoflann
  ${cknn_bench_ompl_library} ${CKNN_BENCH_LZ4} CLI11::CLI11)
target_compile_options(cknn-bench PRIVATE ${cknn_bench_default_opt})
# FLANN runs its batch searches on SearchParams::cores threads through OpenMP; without it (or under
# ThreadSanitizer, which does not see OpenMP's synchronisation) flann-static's batch rows run on one
# thread only and are left out above one. Only bench_r3.cpp, which holds FLANN, is compiled with it.
find_package(OpenMP COMPONENTS CXX)
if(OpenMP_CXX_FOUND AND NOT CMAKE_CXX_FLAGS MATCHES "-fsanitize=thread")
  separate_arguments(cknn_bench_omp UNIX_COMMAND "${OpenMP_CXX_FLAGS}")
  set_property(SOURCE bench_r3.cpp APPEND PROPERTY COMPILE_OPTIONS ${cknn_bench_omp})
  target_link_libraries(cknn-bench PRIVATE ${OpenMP_CXX_LIBRARIES})
  target_link_options(cknn-bench PRIVATE ${cknn_bench_omp})
endif()
target_compile_definitions(cknn-bench PRIVATE
  CKNN_BENCH_COMPILER="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}"
  CKNN_BENCH_FLAGS="${cknn_bench_flags}"
  CKNN_BENCH_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/plot_bench.py")

# CI's smoke test: the quick mode, which fails on any answer that differs from brute force.
add_test(NAME bench_quick
  COMMAND cknn-bench --quick --no-plots --out ${CMAKE_CURRENT_BINARY_DIR}/bench-quick)
set_tests_properties(bench_quick PROPERTIES LABELS bench TIMEOUT 300)
add_test(NAME bench_usage
  COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:cknn-bench> -P ${CMAKE_CURRENT_SOURCE_DIR}/usage_test.cmake)
set_tests_properties(bench_usage PROPERTIES LABELS bench TIMEOUT 60)
add_test(NAME bench_churn_windows
  COMMAND ${CMAKE_COMMAND} -DEXE=$<TARGET_FILE:cknn-bench> -DOUT=${CMAKE_CURRENT_BINARY_DIR}/bench-churn-windows
          -P ${CMAKE_CURRENT_SOURCE_DIR}/churn_windows_test.cmake)
set_tests_properties(bench_churn_windows PROPERTIES LABELS bench TIMEOUT 120)
