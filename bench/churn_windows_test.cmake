# SPDX-License-Identifier: BSD-3-Clause
# The churn workload at 10^3 values with --churn-windows 1,3: every answer is checked against
# brute force (the bench exits 1 on a mismatch), and each structure reports after exactly the
# windows asked for, once each.
# Run as cmake -DEXE=<cknn-bench> -DOUT=<dir> -P churn_windows_test.cmake.
execute_process(COMMAND ${EXE} --quick --workloads churn --sizes 1000 --churn-windows 3,1,3 --no-plots --out ${OUT}
                RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE log)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cknn-bench churn exited ${rc}:\n${log}")
endif()
file(STRINGS ${OUT}/results.csv rows REGEX "^cknn-concurrent,churn-(r3-window|se3-random),1000,1,1/w[0-9]+/erase\\+insert,")
set(windows "")
foreach(r IN LISTS rows)
  string(REGEX MATCH "1/w([0-9]+)/" m "${r}")
  list(APPEND windows ${CMAKE_MATCH_1})
endforeach()
if(NOT windows STREQUAL "1;3;1;3")
  message(FATAL_ERROR "cknn-concurrent's one-thread erase+insert rows came after windows '${windows}', not 1;3;1;3 (window, then random)")
endif()
