# SPDX-License-Identifier: BSD-3-Clause
# The Python package, installed and used: installs component `python` of the built tree BUILD into
# the temporary root WORK/root (DESTDIR, prefix /prefix), checks that the extension file MODULE
# landed in the package folder cknn/ of the install folder DIR (relative to the prefix, or
# absolute), runs PYTHON on check.py with DIR as the only PYTHONPATH entry (and WORK as the working
# directory, so that neither the build tree nor the source tree is on sys.path), then removes the
# root. A build without the module prints "python_install: skipped" (the test's
# SKIP_REGULAR_EXPRESSION). Fails on the first step that fails.
if(NOT MODULE)
  message("python_install: skipped: this build has no Python module (CKNN_BUILD_PYTHON is off or pybind11 "
          "was not found)")
  return()
endif()
function(step)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out WORKING_DIRECTORY ${WORK})
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${ARGN}\n${out}")
  endif()
endfunction()
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
step(${CMAKE_COMMAND} -E env DESTDIR=${WORK}/root
     ${CMAKE_COMMAND} --install ${BUILD} --component python --prefix /prefix)
if(IS_ABSOLUTE "${DIR}")
  set(site ${WORK}/root${DIR})
else()
  set(site ${WORK}/root/prefix/${DIR})
endif()
if(NOT EXISTS ${site}/cknn/${MODULE})
  file(GLOB_RECURSE installed RELATIVE ${WORK}/root ${WORK}/root/*)
  message(FATAL_ERROR "cmake --install --component python put no ${MODULE} into ${site}/cknn (is "
                      "cknn_python built?); it installed: ${installed}")
endif()
step(${CMAKE_COMMAND} -E env --unset=PYTHONHOME --unset=PYTHONSTARTUP PYTHONPATH=${site} PYTHONNOUSERSITE=1
     ${PYTHON} ${CHECK} ${site})
file(REMOVE_RECURSE ${WORK}/root)
message(STATUS "the installed Python module imports from ${DIR} and answers queries")
