# SPDX-License-Identifier: BSD-3-Clause
# cknn-concurrency-bench: memory, reclamation cost, lock waits, degenerate data (issue: concurrency).
add_executable(cknn-concurrency-bench concurrency_bench.cpp)
target_link_libraries(cknn-concurrency-bench PRIVATE cknn::cknn cknn_warnings)
if(NOT CMAKE_BUILD_TYPE OR CMAKE_BUILD_TYPE STREQUAL "Debug")
  message(STATUS "cknn-concurrency-bench: build type '${CMAKE_BUILD_TYPE}' is not optimised; use the release preset for figures")
endif()
if(CKNN_BUILD_TESTS)
  # Smoke test: small sizes; exits non-zero if a degenerate tree answers differently from brute force.
  add_test(NAME concurrency_bench_quick COMMAND cknn-concurrency-bench --quick)
  set_tests_properties(concurrency_bench_quick PROPERTIES LABELS bench TIMEOUT 300)
endif()
