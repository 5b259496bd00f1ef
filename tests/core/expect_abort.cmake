# Runs PROGRAM with ARG and checks how it ends (used by the Result bad-access tests):
#   EXPECT_ABORT = ON:  the run must end abnormally (nonzero status or a signal) and its stderr
#                       must match STDERR_REGEX (an empty regex: stderr must be empty);
#   EXPECT_ABORT = OFF: the run must exit 0.
execute_process(COMMAND ${PROGRAM} ${ARG} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "exit: ${rc}\nstdout: ${out}\nstderr: ${err}")
if(NOT EXPECT_ABORT)
  if(NOT rc STREQUAL "0")
    message(FATAL_ERROR "expected a normal exit, got '${rc}'")
  endif()
  return()
endif()
if(rc STREQUAL "0")
  message(FATAL_ERROR "expected an abort, the program exited normally")
endif()
if(STDERR_REGEX STREQUAL "")
  if(NOT err STREQUAL "")
    message(FATAL_ERROR "expected nothing on stderr")
  endif()
elseif(NOT err MATCHES "${STDERR_REGEX}")
  message(FATAL_ERROR "stderr does not match '${STDERR_REGEX}'")
endif()
