# SPDX-License-Identifier: BSD-3-Clause
add_executable(cknn-example concurrent_se3.cpp)
target_link_libraries(cknn-example PRIVATE cknn::cknn cknn_warnings)

# A space written outside the library (examples/joint_space.hpp), run as a test.
add_executable(cknn-custom-space custom_space.cpp)
target_link_libraries(cknn-custom-space PRIVATE cknn::cknn cknn_warnings)
if(CKNN_BUILD_TESTS)
  add_test(NAME example_custom_space COMMAND cknn-custom-space)
  set_tests_properties(example_custom_space PROPERTIES LABELS core TIMEOUT 120)
endif()
