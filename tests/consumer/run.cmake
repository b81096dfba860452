# SPDX-License-Identifier: BSD-3-Clause
# Installs cknn from SOURCE into WORK/prefix, then configures, builds and runs tests/consumer
# against it. Fails on the first step that fails.
function(step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${ARGN}\n${out}")
  endif()
endfunction()
file(REMOVE_RECURSE ${WORK})
step(${CMAKE_COMMAND} -S ${SOURCE} -B ${WORK}/lib -G ${GENERATOR} -DCMAKE_CXX_COMPILER=${CXX}
     -DCKNN_BUILD_TESTS=OFF -DCKNN_BUILD_EXAMPLES=OFF -DCKNN_BUILD_BENCH=OFF -DCKNN_BUILD_PLANNER=OFF
     -DCKNN_BUILD_PYTHON=OFF
     -DCMAKE_INSTALL_PREFIX=${WORK}/prefix)
step(${CMAKE_COMMAND} --install ${WORK}/lib)
step(${CMAKE_COMMAND} -S ${SOURCE}/tests/consumer -B ${WORK}/consumer -G ${GENERATOR}
     -DCMAKE_CXX_COMPILER=${CXX} -DCMAKE_PREFIX_PATH=${WORK}/prefix)
step(${CMAKE_COMMAND} --build ${WORK}/consumer)
step(${WORK}/consumer/consumer)
message(STATUS "installed cknn found, built against and run")
