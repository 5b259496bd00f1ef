# ctest script (cmake -P): runs magctl-sim the way a user does and checks its exit statuses,
# its messages, the trace file and the --json object (docs/scenarios.md).
# Inputs: -DSIM=<program> -DSRC=<examples/sim> -DWORK=<scratch directory>.
cmake_minimum_required(VERSION 3.25)

set(failures 0)
macro(fail msg)
  message(SEND_ERROR "FAIL: ${msg}")
  math(EXPR failures "${failures} + 1")
endmacro()

file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})

# run(<expected exit status> <args...>): runs the program, leaves OUT and ERR set.
function(run expected)
  execute_process(COMMAND ${SIM} ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc STREQUAL "${expected}")
    fail("magctl-sim ${ARGN}: exit ${rc}, expected ${expected}\n${out}\n${err}")
  endif()
  set(OUT "${out}" PARENT_SCOPE)
  set(ERR "${err}" PARENT_SCOPE)
  set(failures ${failures} PARENT_SCOPE)
endfunction()

function(expect_in text fragment what)
  string(FIND "${text}" "${fragment}" at)
  if(at EQUAL -1)
    fail("${what}: '${fragment}' not in:\n${text}")
  endif()
  set(failures ${failures} PARENT_SCOPE)
endfunction()

# A short run on the thesis's model: 0.25 s at 4 kHz = 1000 samples.
set(good ${WORK}/good.json)
file(WRITE ${good} [=[
{"name": "cli", "duration_s": 0.25, "plant": {"type": "preset"},
 "reference": {"type": "sine", "amplitude_um": 20, "frequency_hz": 50},
 "noise": {"std_um": 0.02}, "quantisation": true, "delay_samples": 1, "saturation_v": 4,
 "controller": {"type": "pid", "kp": 0.02, "ki": 40}, "metrics": [{"from_s": 0.05}]}
]=])

# 1. A refused file: exit 2, the key named, nothing on stdout.
file(WRITE ${WORK}/bad.json [=[{"duration_s": 1, "plant": {"type": "preset"},
 "reference": {"type": "sine", "amplitude_um": 20, "frequency_hz": 50},
 "controller": {"type": "pid", "kp": -0.1}}]=])
run(2 --scenario ${WORK}/bad.json)
expect_in("${ERR}" "/controller/kp: must be a finite number ≥ 0" "refused kp")
if(NOT OUT STREQUAL "")
  fail("a refused file printed on stdout: ${OUT}")
endif()

# 2. An unwritable trace: exit 2, nothing created.
run(2 --scenario ${good} --trace ${WORK}/no-such-dir/trace.csv)
expect_in("${ERR}" "--trace" "unwritable trace")
if(EXISTS ${WORK}/no-such-dir/trace.csv OR EXISTS ${WORK}/no-such-dir/trace.csv.tmp)
  fail("an unwritable trace left a file")
endif()

# 3. The trace: the header and one row per sample, no temporary left.
run(0 --scenario ${good} --trace ${WORK}/trace.csv)
expect_in("${OUT}" "RMS[um]" "table header")
file(STRINGS ${WORK}/trace.csv rows)
list(LENGTH rows n)
list(GET rows 0 header)
if(NOT header STREQUAL "t,r,y_measured,y_true,u,faults")
  fail("trace header: ${header}")
endif()
if(NOT n EQUAL 1001)
  fail("trace rows: ${n}, expected 1 + 1000")
endif()
if(EXISTS ${WORK}/trace.csv.tmp)
  fail("the trace's temporary file was left")
endif()

# 4. --json: one object with the window's figures.
run(0 --scenario ${good} --json)
string(JSON samples GET "${OUT}" samples)
string(JSON rms GET "${OUT}" windows 0 rms_error_um)
string(JSON wn GET "${OUT}" windows 0 samples)
if(NOT samples EQUAL 1000 OR NOT wn EQUAL 800)
  fail("--json samples ${samples} (1000), window samples ${wn} (800)")
endif()
if(NOT rms GREATER 0)
  fail("--json rms_error_um = ${rms}")
endif()

# 5. Usage errors.
run(2)
expect_in("${ERR}" "--scenario FILE.json is required" "no arguments")
run(2 --scenario ${good} --bogus)
expect_in("${ERR}" "unknown argument" "unknown flag")
run(0 --help)
expect_in("${OUT}" "usage: magctl-sim" "help")

# 6. --plot: a PNG when gnuplot is installed, a clear refusal (exit 2, no file) when not.
find_program(GNUPLOT gnuplot)
if(GNUPLOT)
  run(0 --scenario ${good} --plot ${WORK}/run.png)
  file(READ ${WORK}/run.png magic LIMIT 4 HEX)
  if(NOT magic STREQUAL "89504e47")
    fail("--plot did not write a PNG (${magic})")
  endif()
else()
  run(2 --scenario ${good} --plot ${WORK}/run.png)
  expect_in("${ERR}" "gnuplot is not installed" "plot without gnuplot")
endif()

if(failures GREATER 0)
  message(FATAL_ERROR "${failures} check(s) failed")
endif()
