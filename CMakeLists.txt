# SPDX-License-Identifier: BSD-3-Clause
cmake_minimum_required(VERSION 3.22)
project(cknn VERSION 0.1.0 DESCRIPTION "Concurrent exact nearest-neighbour search for robotics spaces"
        LANGUAGES CXX)

if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(cknn_top_level ON)
else()
  set(cknn_top_level OFF)
endif()

option(CKNN_BUILD_TESTS "Build the tests" ${cknn_top_level})
option(CKNN_BUILD_EXAMPLES "Build the examples" ${cknn_top_level})
option(CKNN_BUILD_BENCH "Build cknn-bench and the benchmarks" ${cknn_top_level})
option(CKNN_BUILD_PLANNER "Build the PRRT* planner library and cknn-plan" ${cknn_top_level})
option(CKNN_BUILD_PYTHON "Build the Python module (where pybind11 is found)" ${cknn_top_level})
option(CKNN_WERROR "Treat warnings in cknn's own targets as errors" OFF)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# ---- the library: header-only --------------------------------------------------------------------
add_library(cknn INTERFACE)
add_library(cknn::cknn ALIAS cknn)
target_include_directories(cknn INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(cknn INTERFACE cxx_std_20)
target_link_libraries(cknn INTERFACE Eigen3::Eigen Threads::Threads)

# Everything a user of the library needs is in the component "dev": the headers, the CMake
# package and the pkg-config file (the Debian package holds only this component).
install(TARGETS cknn EXPORT cknnTargets COMPONENT dev)
install(DIRECTORY include/cknn DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT dev)
install(EXPORT cknnTargets NAMESPACE cknn:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cknn COMPONENT dev)
configure_package_config_file(cmake/cknnConfig.cmake.in ${PROJECT_BINARY_DIR}/cknnConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cknn)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/cknnConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/cknnConfig.cmake ${PROJECT_BINARY_DIR}/cknnConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/cknn COMPONENT dev)
# pkg-config: cknn.pc beside the CMake package, finding its prefix relative to itself.
file(RELATIVE_PATH CKNN_PC_TO_PREFIX /prefix/${CMAKE_INSTALL_LIBDIR}/pkgconfig /prefix)
string(REGEX REPLACE "/$" "" CKNN_PC_TO_PREFIX "${CKNN_PC_TO_PREFIX}")
configure_file(cmake/cknn.pc.in ${PROJECT_BINARY_DIR}/cknn.pc @ONLY)
install(FILES ${PROJECT_BINARY_DIR}/cknn.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig COMPONENT dev)
install(FILES LICENSE DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT dev)

# ---- the Debian package: cd build/release && cpack -G DEB ----------------------------------------
if(cknn_top_level)
  set(CPACK_PACKAGE_NAME cknn)
  set(CPACK_PACKAGE_VENDOR "the cknn authors")
  set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "${PROJECT_DESCRIPTION}")
  set(CPACK_RESOURCE_FILE_LICENSE ${PROJECT_SOURCE_DIR}/LICENSE)
  set(CPACK_COMPONENTS_ALL dev)
  set(CPACK_DEB_COMPONENT_INSTALL ON)
  set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
  set(CPACK_DEBIAN_DEV_PACKAGE_NAME libcknn-dev)
  set(CPACK_DEBIAN_PACKAGE_MAINTAINER "the cknn authors")
  set(CPACK_DEBIAN_PACKAGE_SECTION libdevel)
  set(CPACK_DEBIAN_PACKAGE_ARCHITECTURE all)
  set(CPACK_DEBIAN_PACKAGE_DEPENDS "libeigen3-dev (>= 3.4)")
  set(CPACK_DEBIAN_PACKAGE_DESCRIPTION "Header-only C++20 library: a batched concurrent kd-tree for exact
nearest-neighbour search in R^n, SO(2), SO(3), SE(2), SE(3) and weighted products, with wait-free
queries beside concurrent inserts. Use it through find_package(cknn) or pkg-config cknn.")
  include(CPack)
endif()

# ---- warnings for our own targets (never exported) ------------------------------------------------
add_library(cknn_warnings INTERFACE)
target_compile_options(cknn_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow -Wconversion
  $<$<BOOL:${CKNN_WERROR}>:-Werror>)

# ---- parts beyond the library; each directory's CMakeLists finds its own dependencies ------------
# (planner: assimp, FCL, OMPL; bench: Google Benchmark, nanoflann, FLANN, OMPL)
if(CKNN_BUILD_TESTS)
  enable_testing()
endif()
if(CKNN_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(CKNN_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(CKNN_BUILD_PLANNER)
  add_subdirectory(planner)
  add_subdirectory(apps/plan)
endif()
if(CKNN_BUILD_BENCH)
  add_subdirectory(bench)
  add_subdirectory(bench/concurrency)
endif()
# Python module (python/): pybind11 for Debian's /usr/bin/python3 unless Python_EXECUTABLE is set.
if(CKNN_BUILD_PYTHON)
  if(NOT Python_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python the module is built for")
  endif()
  set(PYTHON_EXECUTABLE ${Python_EXECUTABLE})  # pybind11's FindPythonLibsNew reads this name
  find_package(pybind11 CONFIG QUIET)
  if(pybind11_FOUND)
    add_subdirectory(python)
  else()
    message(STATUS "cknn: pybind11 not found (Debian: pybind11-dev); the Python module and its tests are not built")
  endif()
endif()
# The Python module installed (component python) into a temporary root and imported from there by
# Python_EXECUTABLE; skipped where this build has no module.
if(CKNN_BUILD_TESTS)
  if(TARGET cknn_python)
    set(cknn_python_install_args -DMODULE=$<TARGET_FILE_NAME:cknn_python> -DDIR=${CKNN_PYTHON_INSTALL_DIR}
        -DPYTHON=${Python_EXECUTABLE})
  endif()
  add_test(NAME python_install
    COMMAND ${CMAKE_COMMAND} -DBUILD=${PROJECT_BINARY_DIR} -DWORK=${PROJECT_BINARY_DIR}/tests/python_install
            -DCHECK=${PROJECT_SOURCE_DIR}/tests/consumer/check.py ${cknn_python_install_args}
            -P ${PROJECT_SOURCE_DIR}/tests/consumer/python_install.cmake)
  set_tests_properties(python_install PROPERTIES LABELS core TIMEOUT 120
                       SKIP_REGULAR_EXPRESSION "python_install: skipped")
endif()
# OMPL adapter (include/cknn/ompl.hpp): its tests and example need OMPL (Debian: libompl-dev).
find_package(ompl QUIET)
if(ompl_FOUND AND CKNN_BUILD_TESTS)
  add_subdirectory(tests/ompl)
endif()
