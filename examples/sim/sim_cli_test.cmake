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
if(NOT header STREQUAL "t,r,y_measured,y_true,u,faults,u_command")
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
run(2 ${good})
expect_in("${ERR}" "a scenario is given as --scenario FILE.json" "a scenario file without its flag")
run(2 --scenario ${good} --an-option-spelled-out-much-longer-than-forty-characters)
expect_in("${ERR}" "unknown argument '--an-option-spelled-out-much-longer-t...'" "a long argument, cut and marked")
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

# 7. Outputs that name one file, or the scenario: usage errors (exit 2), nothing written.
run(2 --scenario ${good} --trace ${WORK}/same.csv --plot ${WORK}/same.csv)
expect_in("${ERR}" "--trace and --plot name the same file" "trace = plot")
if(EXISTS ${WORK}/same.csv)
  fail("--trace X --plot X wrote X")
endif()
file(COPY_FILE ${good} ${WORK}/victim.json)
file(READ ${WORK}/victim.json scenario_before)
run(2 --scenario ${WORK}/victim.json --trace ${WORK}/victim.json)
expect_in("${ERR}" "--trace and --scenario name the same file" "trace = scenario")
file(READ ${WORK}/victim.json scenario_after)
if(NOT scenario_before STREQUAL scenario_after)
  fail("--trace SCENARIO overwrote the scenario")
endif()

# 8. A stdout that cannot be written: a non-zero exit, not a silent 0.
execute_process(COMMAND ${SIM} --scenario ${good} --json OUTPUT_FILE /dev/full RESULT_VARIABLE rc ERROR_VARIABLE err)
if(rc EQUAL 0)
  fail("--json > /dev/full exited 0")
endif()
expect_in("${err}" "stdout" "stdout failure message")
# A full device: a node of our own (root only), so that a broken build never replaces /dev/full.
execute_process(COMMAND mknod ${WORK}/full c 1 7 RESULT_VARIABLE made_full ERROR_QUIET)
if(made_full EQUAL 0)
  run(2 --scenario ${good} --trace ${WORK}/full)
  expect_in("${ERR}" "--trace ${WORK}/full: cannot be written: No space left on device" "trace on a full device")
  execute_process(COMMAND test -c ${WORK}/full RESULT_VARIABLE full_still_device)
  if(NOT full_still_device EQUAL 0)
    fail("the trace replaced a full device with a file")
  endif()
endif()

# 9. The output rule (docs/tools.md, "Output files"): a file keeps its mode, a symlink stays a
# link to the rewritten target, a device node is written in place and stays a device.
file(WRITE ${WORK}/private.csv "old\n")
file(CHMOD ${WORK}/private.csv PERMISSIONS OWNER_READ OWNER_WRITE)
run(0 --scenario ${good} --trace ${WORK}/private.csv)
execute_process(COMMAND stat -c %a ${WORK}/private.csv OUTPUT_VARIABLE mode OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT mode STREQUAL "600")
  fail("the trace replaced a 0600 file with mode ${mode}")
endif()
file(WRITE ${WORK}/target.csv "old\n")
file(CREATE_LINK target.csv ${WORK}/link.csv SYMBOLIC)
run(0 --scenario ${good} --trace ${WORK}/link.csv)
if(NOT IS_SYMLINK ${WORK}/link.csv)
  fail("the trace replaced its symlink")
endif()
file(STRINGS ${WORK}/target.csv target_rows)
list(LENGTH target_rows n)
if(NOT n EQUAL 1001)
  fail("the symlink's target holds ${n} rows, expected 1001")
endif()
execute_process(COMMAND mknod ${WORK}/null c 1 3 RESULT_VARIABLE made ERROR_QUIET)
if(made EQUAL 0)  # root only: a copy of /dev/null, so the real one is never at stake
  run(0 --scenario ${good} --trace ${WORK}/null)
  execute_process(COMMAND test -c ${WORK}/null RESULT_VARIABLE still_device)
  if(NOT still_device EQUAL 0)
    fail("the trace replaced a character device with a file")
  endif()
endif()
file(GLOB stray ${WORK}/*.tmp*)
if(stray)
  fail("temporaries left: ${stray}")
endif()

# 10. --plot of a long run: the curves are decimated (min/max per pixel column), so gnuplot
# draws 10^6 samples in about a second (it took 27 s when it read every sample).
if(GNUPLOT)
  string(REPLACE "\"duration_s\": 0.25" "\"duration_s\": 250" long_text "${scenario_before}")
  file(WRITE ${WORK}/long.json "${long_text}")
  execute_process(COMMAND ${SIM} --scenario ${WORK}/long.json --plot ${WORK}/long.png
                  RESULT_VARIABLE rc OUTPUT_QUIET ERROR_VARIABLE err TIMEOUT 20)
  if(NOT rc EQUAL 0)
    fail("--plot of 10^6 samples: ${rc} ${err}")
  endif()
  file(READ ${WORK}/long.png magic LIMIT 4 HEX)
  if(NOT magic STREQUAL "89504e47")
    fail("--plot of 10^6 samples did not write a PNG (${magic})")
  endif()
endif()

if(failures GREATER 0)
  message(FATAL_ERROR "${failures} check(s) failed")
endif()
