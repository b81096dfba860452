add_executable(cknn-plan main.cpp)
target_link_libraries(cknn-plan PRIVATE cknn::planner cknn_warnings)
target_compile_definitions(cknn-plan PRIVATE CKNN_PLOT_SCRIPT="${PROJECT_SOURCE_DIR}/scripts/plot_plan.py")
install(TARGETS cknn-plan)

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
  cli_test(cli_bad_number 2 "--time expects a number, got 'soon'" --time soon --out ${out})
  cli_test(cli_unknown_option 2 "unknown option '--fast'" --fast 1 --out ${out})
  cli_test(cli_unknown_structure 2 "unknown nearest-neighbour structure 'kdforest'" --nn kdforest --out ${out})
  cli_test(cli_plans_the_builtin_scene 0 "outputs in" --threads 2 --time 90 --stop-on-solution --seed 1 --no-plot --quiet --out ${out})
endif()

# OMPL's own RRT* on the same problem and checker, for scripts/compare_ompl.sh.
add_executable(cknn-plan-ompl ompl_rrtstar.cpp)
target_link_libraries(cknn-plan-ompl PRIVATE cknn::planner cknn_ompl cknn_warnings)
