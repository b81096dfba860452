# SPDX-License-Identifier: BSD-3-Clause
# Runs cknn-plan with ARGS (arguments separated by |) and checks its exit status is EXPECT_RC and its output
# contains EXPECT_TEXT. Used by ctest: cmake -DPLAN=... -DARGS=... -DEXPECT_RC=... -DEXPECT_TEXT=... -P
string(REPLACE "|" ";" ARGS "${ARGS}")
execute_process(COMMAND ${PLAN} ${ARGS} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc STREQUAL EXPECT_RC)
  message(FATAL_ERROR "cknn-plan ${ARGS}: exit status ${rc}, expected ${EXPECT_RC}\n${out}${err}")
endif()
string(FIND "${out}${err}" "${EXPECT_TEXT}" at)
if(at EQUAL -1)
  message(FATAL_ERROR "cknn-plan ${ARGS}: output lacks '${EXPECT_TEXT}'\n${out}${err}")
endif()
