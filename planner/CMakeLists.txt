# SPDX-License-Identifier: BSD-3-Clause
# cknn_planner: scenes (OMPL.app .cfg + COLLADA via assimp, or the built-in office), FCL collision
# checking and the PRRT* planner with a run-time choice of nearest-neighbour structure.
find_package(assimp REQUIRED CONFIG)
find_package(fcl 0.7 REQUIRED CONFIG)
find_package(ompl REQUIRED)  # Debian's omplConfig.cmake: variables only, no imported target

# OMPL as an imported target whose headers count as system headers (no warnings from them). Only
# libompl itself is linked: Debian's OMPL_LIBRARIES also names the Boost .so development links,
# which libompl-dev does not pull in, and libompl.so records its Boost dependencies itself.
if(NOT TARGET cknn_ompl)
  list(GET OMPL_LIBRARIES 0 cknn_libompl)
  add_library(cknn_ompl INTERFACE IMPORTED GLOBAL)
  set_target_properties(cknn_ompl PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${OMPL_INCLUDE_DIRS}"
    INTERFACE_SYSTEM_INCLUDE_DIRECTORIES "${OMPL_INCLUDE_DIRS}"
    INTERFACE_LINK_LIBRARIES "${cknn_libompl}")
endif()

add_library(cknn_planner STATIC
  src/scene.cpp
  src/builtin_scene.cpp
  src/collision.cpp
  src/nn_index.cpp
  src/prrt_star.cpp
  src/simplify.cpp)
add_library(cknn::planner ALIAS cknn_planner)
target_include_directories(cknn_planner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(cknn_planner PUBLIC cxx_std_20)
target_link_libraries(cknn_planner
  PUBLIC cknn::cknn fcl
  PRIVATE cknn_warnings assimp::assimp cknn_ompl)
if(CKNN_BUILD_TESTS)
  add_subdirectory(tests)
endif()
