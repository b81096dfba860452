# SPDX-License-Identifier: BSD-3-Clause
find_package(CLI11 REQUIRED CONFIG)          # Debian: libcli11-dev
find_package(nlohmann_json REQUIRED CONFIG)  # Debian: nlohmann-json3-dev

add_executable(cknn-plan main.cpp ompl_log.cpp)
target_link_libraries(cknn-plan PRIVATE cknn::planner cknn_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
target_compile_definitions(cknn-plan PRIVATE
  CKNN_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/plot_plan.py" CKNN_VERSION="${PROJECT_VERSION}")
install(TARGETS cknn-plan)

# --nn lockfree: the paper's point-per-node lock-free kd-tree from baselines/, plugged into the
# planner from here (the planner library does not depend on baselines/), when its header is in the
# tree and compiles with this compiler.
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
    }]] CKNN_PLAN_LOCKFREE_COMPILES)
  unset(CMAKE_REQUIRED_INCLUDES)
  unset(CMAKE_REQUIRED_LIBRARIES)
  unset(CMAKE_REQUIRED_FLAGS)
  unset(CMAKE_REQUIRED_QUIET)
  if(CKNN_PLAN_LOCKFREE_COMPILES)
    target_sources(cknn-plan PRIVATE nn_lockfree.cpp)
    target_compile_definitions(cknn-plan PRIVATE CKNN_PLAN_HAVE_LOCKFREE=1)
    # SYSTEM: the baseline's own warnings do not stop cknn's -Werror build.
    target_include_directories(cknn-plan SYSTEM PRIVATE ${PROJECT_SOURCE_DIR}/baselines)
    # GCC 12 reports a false -Warray-bounds inside std::sort of the header's 4-child array.
    set_source_files_properties(nn_lockfree.cpp PROPERTIES COMPILE_OPTIONS -Wno-array-bounds)
  else()
    message(STATUS "cknn-plan: baselines/lockfree_kd_tree.hpp does not compile here; --nn lockfree left out")
  endif()
endif()


if(CKNN_BUILD_TESTS)
  # cli_test(NAME EXPECT_RC EXPECT_TEXT ARGS...): cknn-plan's exit status and messages.
  function(cli_test name rc text)
    string(REPLACE ";" "|" args "${ARGN}")  # the script splits at |
    add_test(NAME ${name} COMMAND ${CMAKE_COMMAND} -DPLAN=$<TARGET_FILE:cknn-plan> "-DARGS=${args}"
             -DEXPECT_RC=${rc} "-DEXPECT_TEXT=${text}" -P ${CMAKE_CURRENT_SOURCE_DIR}/cli_test.cmake)
    set_tests_properties(${name} PROPERTIES LABELS planner TIMEOUT 120)
  endfunction()
  set(out ${CMAKE_CURRENT_BINARY_DIR}/cli_test_out)
  cli_test(cli_missing_scene_file 2 "/no/such/scene.cfg: problem file does not exist"
           --scene /no/such/scene.cfg --out ${out})
  cli_test(cli_help 0 "--samples" --help)
  cli_test(cli_bad_number 2 "--time: expects a number, got 'soon'" --time soon --out ${out})
  cli_test(cli_negative_time 2 "--time: must be positive, got -1" --time -1 --out ${out})
  cli_test(cli_bad_fraction 2 "--range: must be in (0, 1], got 0" --range 0 --out ${out})
  cli_test(cli_bad_count 2 "Could not convert: --samples = many" --samples many --out ${out})
  cli_test(cli_bad_threads 2 "--threads: Value 0 not in range 1 to 1024" --threads 0 --out ${out})
  cli_test(cli_unknown_option 2 "The following argument was not expected: --fast" --fast --out ${out})
  cli_test(cli_unknown_structure 2 "--nn: kdforest not in {cknn," --nn kdforest --out ${out})
  cli_test(cli_plans_the_builtin_scene 0 "outputs in" --threads 2 --time 90 --stop-on-solution --seed 1 --no-plot --quiet --out ${out})
  cli_test(cli_simplifies 0 "simplified in" --threads 2 --time 90 --stop-on-solution --seed 1 --simplify --no-certify --no-plot --quiet --out ${out})

  # Planning in mesh files without a .cfg: test_meshes.cmake writes a unit-cube robot and a room
  # (a floor and a pillar) as OBJ files. mesh_test(NAME EXPECT_RC EXPECT_TEXT START GOAL ARGS...)
  # plans there; --alpha 1 suits the room's size of 10 units.
  set(meshes ${CMAKE_CURRENT_BINARY_DIR}/cli_test_meshes)
  add_test(NAME cli_mesh_files COMMAND ${CMAKE_COMMAND} -DDIR=${meshes}
           -P ${CMAKE_CURRENT_SOURCE_DIR}/test_meshes.cmake)
  set_tests_properties(cli_mesh_files PROPERTIES LABELS planner FIXTURES_SETUP cli_meshes)
  function(mesh_test name rc text start goal)
    cli_test(${name} ${rc} "${text}" --robot ${meshes}/robot.obj --env ${meshes}/room.obj
             --start ${start} --goal ${goal} --alpha 1 --threads 1 --time 60 --stop-on-solution
             --seed 1 --no-plot --quiet --out ${out}/${name} ${ARGN})
    set_tests_properties(${name} PROPERTIES FIXTURES_REQUIRED cli_meshes)
  endfunction()
  set(free_start 2,5,1,1,0,0,0)
  set(free_goal 8,5,1,1,0,0,0)
  mesh_test(cli_mesh_plans 0 "cknn-plan: solved after" ${free_start} ${free_goal})
  mesh_test(cli_mesh_plans_within_given_bounds 0 "cknn-plan: solved after"
            ${free_start} ${free_goal} --bounds -1,-1,0,11,11,4)
  mesh_test(cli_mesh_normalises_a_nearly_unit_quaternion 0 "cknn-plan: solved after"
            2,5,1,1.0005,0,0,0 8,5,1,0.7071,0,0,0.7071)
  mesh_test(cli_mesh_start_in_collision 2
            "--start 4,5,1,1,0,0,0: the robot collides with the environment there"
            4,5,1,1,0,0,0 ${free_goal})
  mesh_test(cli_mesh_goal_in_collision 2
            "--goal 8,5,0.2,1,0,0,0: the robot collides with the environment there"
            ${free_start} 8,5,0.2,1,0,0,0)
  # The room's box grown by the cube's radius, sqrt(3) / 2.
  set(grown_box "(-0.866025, -0.866025, -1.36603)..(10.866, 10.866, 3.86603)")
  mesh_test(cli_mesh_start_outside_default_bounds 2
            "start position (20, 5, 1) lies outside the bounds ${grown_box} (the environment's box"
            20,5,1,1,0,0,0 ${free_goal})
  mesh_test(cli_mesh_goal_outside_given_bounds 2
            "goal position (8, 5, 6) lies outside the bounds (0, 0, 0)..(10, 10, 4)"
            ${free_start} 8,5,6,1,0,0,0 --bounds 0,0,0,10,10,4)
  mesh_test(cli_mesh_pose_with_six_numbers 2
            "--start: expected 7 numbers x,y,z,qw,qx,qy,qz, got 6 in '2,5,1,1,0,0'"
            2,5,1,1,0,0 ${free_goal})
  mesh_test(cli_mesh_pose_not_finite 2 "--goal: 'inf' is not finite" ${free_start} 8,5,inf,1,0,0,0)
  mesh_test(cli_mesh_pose_not_a_number 2 "--goal: 'z' is not a number" ${free_start} 8,5,z,1,0,0,0)
  mesh_test(cli_mesh_quaternion_not_unit 2
            "--start: the quaternion qw,qx,qy,qz = 1.01,0,0,0 has length 1.01, not 1 within 0.001"
            2,5,1,1.01,0,0,0 ${free_goal})
  mesh_test(cli_mesh_bounds_inverted 2 "--bounds: each minimum must be below its maximum"
            ${free_start} ${free_goal} --bounds 0,0,5,10,10,4)
  cli_test(cli_mesh_missing_robot 2 "/no/such/robot.stl: mesh file does not exist"
           --robot /no/such/robot.stl --env ${meshes}/room.obj --start ${free_start}
           --goal ${free_goal} --out ${out})
  cli_test(cli_mesh_unreadable_environment 2 "garbage.stl: assimp cannot read the mesh"
           --robot ${meshes}/robot.obj --env ${meshes}/garbage.stl --start ${free_start}
           --goal ${free_goal} --out ${out})
  set_tests_properties(cli_mesh_unreadable_environment PROPERTIES FIXTURES_REQUIRED cli_meshes)
  cli_test(cli_mesh_conflicts_with_scene 2 "--scene excludes --robot" --scene builtin
           --robot r.obj --env e.obj --start ${free_start} --goal ${free_goal} --out ${out})
  cli_test(cli_mesh_robot_needs_env 2 "--robot requires --env" --robot r.obj
           --start ${free_start} --goal ${free_goal} --out ${out})
  cli_test(cli_mesh_start_needs_robot 2 "--start requires --robot" --start ${free_start}
           --out ${out})
  cli_test(cli_runs_positive 2 "--runs: Value 0 not in range 1 to 1000000" --runs 0 --out ${out})
  cli_test(cli_ompl_log_unwritable 2 "/no/such/dir/runs.log: cannot write the OMPL log"
           --ompl-log /no/such/dir/runs.log --time 1 --out ${out})

  # --runs and --ompl-log: three runs in the test room, read back by the log reader, which checks
  # the format, the declared properties, the seeds and that run 1 agrees with stats.json.
  set(log_out ${CMAKE_CURRENT_BINARY_DIR}/ompl_log_test_out)
  set(log_args --robot ${meshes}/robot.obj --env ${meshes}/room.obj --start ${free_start}
      --goal ${free_goal} --alpha 1 --threads 1 --samples 400 --time 60 --runs 3 --seed 5
      --simplify --no-plot --quiet --out ${log_out})
  set(log_checks --planner geometric_PRRTstar --runs 3 --seeds 5 --stats ${log_out}/stats.json
      "--property=time REAL" "--property=memory REAL" "--property=status ENUM"
      "--property=solved BOOLEAN" "--property=approximate solution BOOLEAN"
      "--property=best cost REAL" "--property=graph states INTEGER"
      "--property=graph motions INTEGER" "--property=iterations INTEGER"
      "--property=solution length REAL" "--property=solution segments INTEGER"
      "--property=simplified solution length REAL" "--property=seed INTEGER"
      "--progress=time REAL" "--progress=best cost REAL" "--progress=iterations INTEGER"
      "--progress=graph states INTEGER")
  string(REPLACE ";" "|" log_args "${log_args}")
  string(REPLACE ";" "|" log_checks "${log_checks}")
  add_test(NAME cli_ompl_log_reads_back
           COMMAND ${CMAKE_COMMAND} -DPLAN=$<TARGET_FILE:cknn-plan>
                   -DREADER=${PROJECT_SOURCE_DIR}/scripts/read_ompl_benchmark_log.py
                   -DLOG=${log_out}/runs.log "-DARGS=${log_args}" "-DCHECKS=${log_checks}"
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/ompl_log_test.cmake)
  set_tests_properties(cli_ompl_log_reads_back PROPERTIES LABELS planner TIMEOUT 120
                       FIXTURES_REQUIRED cli_meshes SKIP_REGULAR_EXPRESSION "skipped: ")
endif()

# OMPL's own RRT* on the same problem and checker: the baseline of scripts/compare_ompl.sh.
add_executable(cknn-plan-ompl ompl_baseline.cpp)
target_link_libraries(cknn-plan-ompl PRIVATE cknn::planner cknn_ompl cknn_warnings CLI11::CLI11 nlohmann_json::nlohmann_json)
if(CKNN_BUILD_TESTS)
  # Paired mode: fed cknn-plan's samples and motion checks, OMPL's RRT* grows cknn-plan's tree
  # (seed 6 solves the built-in office at 9,047 samples; with OMPL's own motion checks the trees
  # differ there, 3,695 against 3,683 nodes, so both options are needed to pass).
  add_test(NAME cli_ompl_paired_grows_the_same_tree
           COMMAND ${CMAKE_COMMAND} -DPLAN=$<TARGET_FILE:cknn-plan> -DOMPL=$<TARGET_FILE:cknn-plan-ompl>
                   -DOUT=${CMAKE_CURRENT_BINARY_DIR}/paired_test_out -DSEED=6 -DSAMPLES=30000
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/paired_test.cmake)
  set_tests_properties(cli_ompl_paired_grows_the_same_tree PROPERTIES LABELS planner TIMEOUT 300)
endif()
