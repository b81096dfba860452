# SPDX-License-Identifier: BSD-3-Clause
# cknn-plan at one thread with --nearest-only and cknn-plan-ompl --cknn-samples
# --cknn-motion-checks, on the same
# scene, seed and sample budget, must grow the same tree: the same number of nodes and the first
# solution at the same sample. Used by ctest: cmake -DPLAN=... -DOMPL=... -DOUT=... -DSEED=...
# -DSAMPLES=... [-DOMPL_FLAGS=a|b] -P
if(NOT DEFINED OMPL_FLAGS)
  set(OMPL_FLAGS "--cknn-samples|--cknn-motion-checks")
endif()
string(REPLACE "|" ";" OMPL_FLAGS "${OMPL_FLAGS}")
execute_process(COMMAND ${PLAN} --threads 1 --no-certify --nearest-only --samples ${SAMPLES} --time 600 --seed ${SEED}
                        --no-plot --quiet --out ${OUT}/cknn RESULT_VARIABLE rc_c OUTPUT_VARIABLE out_c ERROR_VARIABLE out_c)
execute_process(COMMAND ${OMPL} --samples ${SAMPLES} --time 600 --seed ${SEED} ${OMPL_FLAGS} --out ${OUT}/ompl
                RESULT_VARIABLE rc_o OUTPUT_VARIABLE out_o ERROR_VARIABLE out_o)
foreach(side c o)
  if(NOT rc_${side} MATCHES "^[01]$")
    message(FATAL_ERROR "a planner failed (exit status ${rc_${side}}):\n${out_${side}}")
  endif()
endforeach()
file(READ ${OUT}/cknn/stats.json cknn)
file(READ ${OUT}/ompl/stats.json ompl)
string(JSON first TYPE "${cknn}" first_solution_samples)
if(NOT first STREQUAL "NUMBER")
  message(FATAL_ERROR "cknn-plan did not solve within ${SAMPLES} samples: pick a seed that does")
endif()
foreach(key samples tree_nodes first_solution_samples)
  string(JSON c GET "${cknn}" ${key})
  string(JSON o GET "${ompl}" ${key})
  if(NOT c STREQUAL o)
    message(FATAL_ERROR "${key}: cknn-plan ${c}, cknn-plan-ompl ${o}: the trees differ")
  endif()
  message(STATUS "${key}: ${c} in both")
endforeach()
