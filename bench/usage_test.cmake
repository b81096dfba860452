# SPDX-License-Identifier: BSD-3-Clause
# cknn-bench's command line: --help exits 0 and names every option and operation; each usage error
# exits 2.
# Run as cmake -DEXE=<cknn-bench> -P usage_test.cmake.
execute_process(COMMAND ${EXE} --help RESULT_VARIABLE rc OUTPUT_VARIABLE help)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "--help exited ${rc}")
endif()
foreach(o --quick --out --threads --sizes --workloads --structures --repeats --budget-ms --samples --seed
          --planner-max --churn-budget-s --churn-windows --churn-batch --no-plots)
  string(FIND "${help}" "${o}" at)
  if(at LESS 0)
    message(FATAL_ERROR "--help does not list ${o}")
  endif()
endforeach()
foreach(op insert build nearest knn radius step batch-nearest batch-knn batch-radius nearest-eps0.1 knn-eps1)
  string(FIND "${help}" " ${op}" at)
  if(at LESS 0)
    message(FATAL_ERROR "--help does not name the operation ${op}")
  endif()
endforeach()
foreach(bad "--bogus" "--sizes;0" "--sizes;4294967296" "--threads;0" "--threads;1.5" "--workloads;r4"
            "--repeats" "--repeats;x" "--budget-ms;-1" "--samples;0" "--seed;x" "--planner-max;0" "--churn-budget-s;0" "--churn-windows;0"
            "--churn-windows;2.5" "--churn-batch;0" "--churn-batch;65" "stray")
  execute_process(COMMAND ${EXE} ${bad} RESULT_VARIABLE rc OUTPUT_QUIET ERROR_QUIET)
  if(NOT rc EQUAL 2)
    message(FATAL_ERROR "cknn-bench ${bad} exited ${rc}, not 2")
  endif()
endforeach()
