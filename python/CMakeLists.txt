# SPDX-License-Identifier: BSD-3-Clause
# The Python package `cknn` (python/cknn/ plus the pybind11 extension cknn._cknn), built for the
# interpreter in Python_EXECUTABLE into ${PROJECT_BINARY_DIR}/python/cknn, so that PYTHONPATH=
# ${PROJECT_BINARY_DIR}/python imports it; setup.py builds the target cknn_python alone for wheels.
pybind11_add_module(cknn_python cknn_module.cpp point_tree.cpp)
set_target_properties(cknn_python PROPERTIES OUTPUT_NAME _cknn
                      LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python/cknn)
target_compile_definitions(cknn_python PRIVATE CKNN_VERSION="${PROJECT_VERSION}")
target_link_libraries(cknn_python PRIVATE cknn::cknn cknn_warnings)
set(cknn_python_files __init__.py _ckdtree.py _cknn.pyi py.typed)
foreach(f IN LISTS cknn_python_files)
  configure_file(cknn/${f} ${PROJECT_BINARY_DIR}/python/cknn/${f} COPYONLY)
endforeach()

# Where this interpreter finds modules under CMAKE_INSTALL_PREFIX (Debian:
# lib/python3.11/dist-packages).
if(NOT CKNN_PYTHON_INSTALL_DIR)
  execute_process(COMMAND ${Python_EXECUTABLE} -c [=[
import os, sys, sysconfig
scheme = sysconfig.get_default_scheme()
base = sys.prefix + ('/local' if scheme == 'posix_local' else '')
print(os.path.relpath(sysconfig.get_path('platlib', scheme), base))]=]
    OUTPUT_VARIABLE cknn_python_rel OUTPUT_STRIP_TRAILING_WHITESPACE COMMAND_ERROR_IS_FATAL ANY)
  set(CKNN_PYTHON_INSTALL_DIR ${cknn_python_rel} CACHE STRING
      "Install folder of the Python package, relative to the prefix")
endif()
# OPTIONAL: installing the headers alone from a configured but unbuilt tree must still work.
install(TARGETS cknn_python LIBRARY DESTINATION ${CKNN_PYTHON_INSTALL_DIR}/cknn COMPONENT python
        OPTIONAL)
list(TRANSFORM cknn_python_files PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/cknn/)
install(FILES ${cknn_python_files} DESTINATION ${CKNN_PYTHON_INSTALL_DIR}/cknn COMPONENT python)

if(CKNN_BUILD_TESTS)
  add_test(NAME python_tests
    COMMAND ${Python_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(python_tests PROPERTIES LABELS core TIMEOUT 120
                       ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python")
  # scipy's own kd-tree tests, read from the installed scipy and run against cknn.cKDTree;
  # skipped (with the reason) where python3-scipy or python3-pytest is missing.
  add_test(NAME python_scipy_kdtree
    COMMAND ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tests/run_scipy_kdtree_tests.py)
  set_tests_properties(python_scipy_kdtree PROPERTIES LABELS core TIMEOUT 300
                       ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python"
                       SKIP_REGULAR_EXPRESSION "scipy_kdtree_tests: skipped")
  # The wheel, built from an sdist of this source tree with its own CMake build of the module,
  # installed into a fresh venv and imported from there; skipped (with the reason) where
  # python3-venv, python3-build, python3-wheel or python3-setuptools is missing.
  add_test(NAME python_wheel
    COMMAND ${CMAKE_COMMAND} -E env CMAKE_BUILD_PARALLEL_LEVEL=2
            ${Python_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/tests/wheel_install.py
            ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/tests/python_wheel)
  set_tests_properties(python_wheel PROPERTIES LABELS core TIMEOUT 900
                       SKIP_REGULAR_EXPRESSION "python_wheel: skipped")
endif()
