# magctl-rt-latency's refused command lines: exit 2, the option named on stderr, nothing run.
function(expect_refused why)
  execute_process(COMMAND ${RT_LATENCY} ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 2)
    message(FATAL_ERROR "${ARGN}: exit ${rc}, expected 2 (${why})\nstdout: ${out}\nstderr: ${err}")
  endif()
  if(NOT out STREQUAL "")
    message(FATAL_ERROR "${ARGN}: ran, printed\n${out}")
  endif()
  foreach(option IN LISTS expect_options)
    if(NOT err MATCHES "^magctl-rt-latency: [^\n]*${option}")
      message(FATAL_ERROR "${ARGN}: stderr does not name ${option}:\n${err}")
    endif()
  endforeach()
endfunction()

# A duration whose deadlines overflow the count (it once wrapped to 1 tick and exited 0).
set(expect_options --duration)
expect_refused("too long" --duration 1e300)
expect_refused("too long at the rate given" --rate 1e6 --duration 1e7)
# --duration and --ticks are one choice, not two.
set(expect_options --duration --ticks)
expect_refused("both given" --duration 0.01 --ticks 5)
expect_refused("both given, either order" --ticks 5 --duration 0.01)
