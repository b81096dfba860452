# SPDX-License-Identifier: BSD-3-Clause
# Runs cknn-plan with ARGS (separated by |), which must write an OMPL benchmark log LOG, then
# checks that log with scripts/read_ompl_benchmark_log.py and CHECKS (separated by |). cknn-plan
# may exit 0 or 1 (a run without a solution is still a run of the log). Without /usr/bin/python3
# it prints "skipped: ..." (the test's SKIP_REGULAR_EXPRESSION) and stops. Used by ctest:
#   cmake -DPLAN=... -DREADER=... -DLOG=... -DARGS=... -DCHECKS=... -P ompl_log_test.cmake
if(NOT EXISTS /usr/bin/python3)
  message("skipped: the log reader needs /usr/bin/python3")
  return()
endif()
string(REPLACE "|" ";" ARGS "${ARGS}")
string(REPLACE "|" ";" CHECKS "${CHECKS}")
file(REMOVE "${LOG}")
execute_process(COMMAND ${PLAN} ${ARGS} --ompl-log ${LOG}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT (rc STREQUAL "0" OR rc STREQUAL "1"))
  message(FATAL_ERROR "cknn-plan ${ARGS}: exit status ${rc}\n${out}${err}")
endif()
execute_process(COMMAND /usr/bin/python3 ${READER} ${LOG} ${CHECKS}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc STREQUAL "0")
  message(FATAL_ERROR "${READER} ${LOG}: exit status ${rc}\n${out}${err}")
endif()
message("${out}")
