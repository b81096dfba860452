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
  src/prrt_star.cpp)
add_library(cknn::planner ALIAS cknn_planner)
target_include_directories(cknn_planner PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_features(cknn_planner PUBLIC cxx_std_20)
target_link_libraries(cknn_planner
  PUBLIC cknn::cknn fcl
  PRIVATE cknn_warnings assimp::assimp cknn_ompl)
# The lock-free point-per-node kd-tree of the paper (--nn lockfree), when its header is in the tree
# and compiles with this compiler (it is another engineer's work in progress).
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
    }]] CKNN_PLANNER_LOCKFREE_COMPILES)
  unset(CMAKE_REQUIRED_INCLUDES)
  unset(CMAKE_REQUIRED_LIBRARIES)
  unset(CMAKE_REQUIRED_FLAGS)
  unset(CMAKE_REQUIRED_QUIET)
  if(CKNN_PLANNER_LOCKFREE_COMPILES)
    target_sources(cknn_planner PRIVATE src/nn_lockfree.cpp)
    target_compile_definitions(cknn_planner PUBLIC CKNN_PLANNER_HAVE_LOCKFREE=1)
    # SYSTEM: the baseline is another engineer's work in progress; its warnings are not ours.
    target_include_directories(cknn_planner SYSTEM PRIVATE ${PROJECT_SOURCE_DIR}/baselines)
    # GCC 12 reports a false -Warray-bounds inside std::sort of the header's 4-child array.
    set_source_files_properties(src/nn_lockfree.cpp PROPERTIES COMPILE_OPTIONS -Wno-array-bounds)
  else()
    message(STATUS "cknn-plan: baselines/lockfree_kd_tree.hpp does not compile here; --nn lockfree left out")
  endif()
endif()

if(CKNN_BUILD_TESTS)
  add_subdirectory(tests)
endif()
