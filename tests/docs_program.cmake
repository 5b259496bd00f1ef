# Runs a program extracted from the docs; it must exit 0 and, when the docs give its output
# (a "// Output:" comment block at the end of the program), print exactly that.
execute_process(COMMAND ${PROGRAM} OUTPUT_VARIABLE out ERROR_VARIABLE err RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${PROGRAM} exited with ${rc}\nstdout:\n${out}\nstderr:\n${err}")
endif()
file(READ ${EXPECTED} expected)
if(NOT expected STREQUAL "" AND NOT out STREQUAL expected)
  message(FATAL_ERROR "${PROGRAM} printed\n${out}\nbut the docs say it prints\n${expected}")
endif()
message("${out}")
