# SPDX-License-Identifier: BSD-3-Clause
# The churn workload at 10^3 values with --churn-windows 1,3: every answer is checked against
# brute force (the bench exits 1 on a mismatch), and each structure reports after exactly the
# windows asked for, once each, with its erase on the fresh structure (the floor of erase+insert);
# then the same with range erases of 8 (--churn-batch).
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
# Beside each erase+insert row, the erase on the fresh structure that the summary's floor uses:
# 62 erases at 10^3 values (n / 16), one at a time and 16 to a call, each with a positive time.
file(STRINGS ${OUT}/results.csv erases REGEX "^cknn-concurrent,churn-(r3-window|se3-random),1000,1,1/w[0-9]+/erase(16)?-at-n,")
list(LENGTH erases count)
if(NOT count EQUAL 8)
  message(FATAL_ERROR "expected 8 one-thread erase-at-n and erase16-at-n rows of cknn-concurrent, found ${count}")
endif()
foreach(r IN LISTS erases)
  # locking, ns min, median, max, throughput, lock wait share, repeats, ops
  string(REGEX MATCH "/erase(16)?-at-n,[^,]*,[^,]*,([^,]*),[^,]*,[^,]*,[^,]*,[^,]*,([^,]*)," m "${r}")
  set(median "${CMAKE_MATCH_2}")
  set(ops "${CMAKE_MATCH_3}")
  if(NOT ops EQUAL 62 OR NOT median GREATER 0)
    message(FATAL_ERROR "erase-at-n row with ${ops} erases (want 62) and ${median} ns each: ${r}")
  endif()
endforeach()
# Batched churn (range erases of 8): the same checks against brute force, so the batch must keep
# the structure holding exactly the live values.
execute_process(COMMAND ${EXE} --quick --workloads churn --sizes 1000 --churn-windows 2 --churn-batch 8 --no-plots
                        --out ${OUT}/batch
                RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE log)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "cknn-bench churn --churn-batch 8 exited ${rc}:\n${log}")
endif()
file(STRINGS ${OUT}/batch/results.csv rows REGEX "^cknn-concurrent,churn-(r3-window|se3-random),1000,[12],(1|2q|2c)/w2/erase\\+insert,")
list(LENGTH rows count)
if(NOT count EQUAL 6)
  message(FATAL_ERROR "expected 6 erase+insert rows of cknn-concurrent with --churn-batch 8 (2 patterns x 3 modes), found ${count}")
endif()
