find_package(GTest REQUIRED)
include(GoogleTest)

# cknn_test(NAME SOURCES...): one GoogleTest executable, registered with ctest (test names
# prefixed with PREFIX when that variable is set).
function(cknn_test name)
  add_executable(${name} ${ARGN})
  target_link_libraries(${name} PRIVATE cknn::cknn cknn_warnings GTest::gtest GTest::gtest_main)
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 TEST_PREFIX "${PREFIX}" PROPERTIES LABELS core)
endfunction()

cknn_test(spaces_test spaces_test.cpp)
cknn_test(kd_tree_test kd_tree_test.cpp)  # every space under concurrent, and the rest
set(PREFIX "locked.")
cknn_test(kd_tree_locked_test kd_tree_test.cpp)
target_compile_definitions(kd_tree_locked_test PRIVATE CKNN_TEST_POLICY=1)
set(PREFIX "single_thread.")
cknn_test(kd_tree_single_thread_test kd_tree_test.cpp)
target_compile_definitions(kd_tree_single_thread_test PRIVATE CKNN_TEST_POLICY=2)
set(PREFIX "")
cknn_test(bad_input_test bad_input_test.cpp)
cknn_test(concurrency_test concurrency_test.cpp)
cknn_test(stress_test stress_test.cpp)
cknn_test(edges_test edges_test.cpp)
cknn_test(bulk_insert_test bulk_insert_test.cpp)
cknn_test(batch_test batch_test.cpp)
cknn_test(approx_test approx_test.cpp)
cknn_test(alloc_failure_test alloc_failure_test.cpp)  # replaces the global operator new

# A consumer built against an installed copy: proves install(EXPORT) + find_package(cknn) work.
add_test(NAME install_consumer
  COMMAND ${CMAKE_COMMAND} -DSOURCE=${PROJECT_SOURCE_DIR} -DWORK=${CMAKE_CURRENT_BINARY_DIR}/install_consumer
          -DGENERATOR=${CMAKE_GENERATOR} -DCXX=${CMAKE_CXX_COMPILER}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.cmake)
set_tests_properties(install_consumer PROPERTIES LABELS core TIMEOUT 300)
