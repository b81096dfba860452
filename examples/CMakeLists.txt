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

# The code blocks of README.md and docs/*.md, kept here as whole files: built and run as tests,
# and scripts/check_doc_blocks.py (test doc_blocks) checks that every block equals its file.
foreach(name readme_quickstart readme_concurrent_se3 readme_key_of docs_spaces_using_it)
  add_executable(cknn-${name} ${name}.cpp)
  target_link_libraries(cknn-${name} PRIVATE cknn::cknn cknn_warnings)
  if(CKNN_BUILD_TESTS)
    add_test(NAME doc_example_${name} COMMAND cknn-${name})
    set_tests_properties(doc_example_${name} PROPERTIES LABELS "core;docs" TIMEOUT 120)
  endif()
endforeach()

if(CKNN_BUILD_TESTS)
  if(Python_EXECUTABLE)
    set(cknn_docs_python ${Python_EXECUTABLE})
  else()
    find_program(cknn_docs_python NAMES python3)
  endif()
  if(cknn_docs_python)
    add_test(NAME doc_blocks
             COMMAND ${cknn_docs_python} ${PROJECT_SOURCE_DIR}/scripts/check_doc_blocks.py
                     ${PROJECT_SOURCE_DIR})
    add_test(NAME doc_links
             COMMAND ${cknn_docs_python} ${PROJECT_SOURCE_DIR}/scripts/check_links.py
                     ${PROJECT_SOURCE_DIR})
    set_tests_properties(doc_blocks doc_links PROPERTIES LABELS "core;docs" TIMEOUT 60)
  endif()
  # The Python module and the OMPL adapter's dependencies are defined after this directory, so
  # the tests that need them are registered at the end of the top-level directory.
  cmake_language(DEFER DIRECTORY ${PROJECT_SOURCE_DIR} CALL cknn_register_deferred_doc_examples)
endif()

function(cknn_register_deferred_doc_examples)
  set(dir ${PROJECT_SOURCE_DIR}/examples)
  if(TARGET cknn_python)
    foreach(name readme_quickstart docs_python_interface docs_python_ckdtree)
      add_test(NAME doc_example_${name}_py COMMAND ${Python_EXECUTABLE} ${dir}/${name}.py)
      set_tests_properties(doc_example_${name}_py PROPERTIES LABELS "core;docs" TIMEOUT 120
                           ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python")
    endforeach()
  endif()
  if(TARGET cknn_ompl_deps)  # tests/ompl/CMakeLists.txt: OMPL found
    add_executable(cknn-docs_ompl_weights ${dir}/docs_ompl_weights.cpp)
    target_link_libraries(cknn-docs_ompl_weights PRIVATE cknn_ompl_deps cknn_warnings)
    add_test(NAME doc_example_docs_ompl_weights COMMAND cknn-docs_ompl_weights)
    set_tests_properties(doc_example_docs_ompl_weights PROPERTIES LABELS "ompl;docs" TIMEOUT 120)
  endif()
endfunction()
