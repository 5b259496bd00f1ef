# ctest script (cmake -P): runs the magctl-identify program the way a user does and checks its
# exit statuses, its messages and the keys and values of its --json object (docs/tools.md).
# Inputs: -DIDENTIFY=<program> -DWORK=<scratch directory>.
#
# The data are exact integers made here: u from a linear congruential generator in [-50, 50],
# e in {-1, 0, 1}, y(t) = 2 u(t) + 3 u(t-1) + e(t) (u(-1) = 0). Expected values come from that
# construction: the FIR(nb = 2, nk = 0) estimate has standard error sqrt(var e / (N var u)) ≈
# sqrt(0.67 / (400 · 850)) ≈ 0.0014, so |b − [2, 3]| < 0.02 is > 10 standard errors; the noise
# variance is ≈ var e ≈ 2/3.
cmake_minimum_required(VERSION 3.25)

set(failures 0)
macro(fail msg)
  message(SEND_ERROR "FAIL: ${msg}")
  math(EXPR failures "${failures} + 1")
endmacro()

file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})

# --- data -------------------------------------------------------------------------------------
set(state 12345)
set(prev 0)
set(lines "u,y\n")
foreach(t RANGE 399)
  math(EXPR state "(${state} * 1103515245 + 12345) % 2147483648")
  math(EXPR u "(${state} / 65536) % 101 - 50")
  math(EXPR state "(${state} * 1103515245 + 12345) % 2147483648")
  math(EXPR e "(${state} / 65536) % 3 - 1")
  math(EXPR y "2 * ${u} + 3 * ${prev} + ${e}")
  string(APPEND lines "${u},${y}\n")
  set(prev ${u})
endforeach()
set(good ${WORK}/fir.csv)
file(WRITE ${good} "${lines}")

# --- helpers ----------------------------------------------------------------------------------
# run(<expected exit status> <args...>): runs the program, leaves OUT and ERR set.
function(run expected)
  execute_process(COMMAND ${IDENTIFY} ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  set(OUT "${out}" PARENT_SCOPE)
  set(ERR "${err}" PARENT_SCOPE)
  if(NOT rc STREQUAL expected)
    message(SEND_ERROR "FAIL: magctl-identify ${ARGN}: exit ${rc}, expected ${expected}\nstdout: ${out}\nstderr: ${err}")
    set(RUN_FAILED 1 PARENT_SCOPE)
  else()
    set(RUN_FAILED 0 PARENT_SCOPE)
  endif()
endfunction()


# --- success: FIR with --json -------------------------------------------------------------------
run(0 --data ${good} --model fir --nb 2 --nk 0 --json)
if(NOT RUN_FAILED)
  string(JSON type ERROR_VARIABLE jerr TYPE "${OUT}")
  if(NOT type STREQUAL "OBJECT")
    fail("--json output is not one JSON object: ${jerr}\n${OUT}")
  else()
    foreach(key model a b c d f nk intercept fit_percent prediction_fit_percent noise_variance aic bic fpe
                condition_number sample_time std_errors covariance)
      string(JSON ignored ERROR_VARIABLE jerr GET "${OUT}" ${key})
      if(jerr)
        fail("--json has no key '${key}'")
      endif()
    endforeach()
    string(JSON model GET "${OUT}" model)
    string(JSON nk GET "${OUT}" nk)
    string(JSON intercept_type TYPE "${OUT}" intercept)
    string(JSON a_len LENGTH "${OUT}" a)
    string(JSON a0 GET "${OUT}" a 0)
    string(JSON b_len LENGTH "${OUT}" b)
    string(JSON b0 GET "${OUT}" b 0)
    string(JSON b1 GET "${OUT}" b 1)
    string(JSON f_len LENGTH "${OUT}" f)
    string(JSON f0 GET "${OUT}" f 0)
    string(JSON fit GET "${OUT}" fit_percent)
    string(JSON pfit GET "${OUT}" prediction_fit_percent)
    string(JSON var GET "${OUT}" noise_variance)
    string(JSON cond GET "${OUT}" condition_number)
    string(JSON aic GET "${OUT}" aic)
    if(NOT model STREQUAL "fir")
      fail("model = ${model}, expected fir")
    endif()
    if(NOT nk EQUAL 0)
      fail("nk = ${nk}, expected 0")
    endif()
    if(NOT intercept_type STREQUAL "NULL")
      fail("intercept is ${intercept_type}, expected null without --intercept")
    endif()
    if(NOT a_len EQUAL 1 OR NOT a0 EQUAL 1 OR NOT f_len EQUAL 1 OR NOT f0 EQUAL 1)
      fail("a and f of a FIR model must be [1]: a has ${a_len} (a0 = ${a0}), f has ${f_len} (f0 = ${f0})")
    endif()
    if(NOT b_len EQUAL 2 OR b0 LESS 1.98 OR b0 GREATER 2.02 OR b1 LESS 2.98 OR b1 GREATER 3.02)
      fail("b = [${b0}, ${b1}] (${b_len} coefficients), expected [2, 3] within 0.02")
    endif()
    if(var LESS 0.5 OR var GREATER 0.85)
      fail("noise_variance = ${var}, expected about 2/3")
    endif()
    # ‖e‖/‖y − ȳ‖ ≈ sqrt(0.67 / (13 · 850)) ≈ 0.008: both fits ≈ 99.2 %.
    if(fit LESS 98.5 OR fit GREATER 99.8 OR pfit LESS 98.5 OR pfit GREATER 99.8)
      fail("fit_percent = ${fit}, prediction_fit_percent = ${pfit}, expected about 99.2")
    endif()
    if(cond LESS 1 OR cond GREATER 1.5)
      fail("condition_number = ${cond}, expected about 1 (two nearly orthogonal white columns)")
    endif()
    if(aic GREATER -100)
      fail("aic = ${aic}, expected N ln V + 2p ≈ 400 ln(0.67) + 4 ≈ -156")
    endif()
    # BIC − AIC = p (ln N − 2) = 2 (ln 400 − 2) = 7.98 > 0 (CMake has no floating-point
    # arithmetic: the exact relation is checked by identify_app_test).
    string(JSON bic GET "${OUT}" bic)
    if(NOT bic GREATER aic)
      fail("bic = ${bic}, expected aic + 7.98 = ${aic} + 7.98")
    endif()
    # Standard errors of b0, b1 ≈ sqrt(var e / (N var u)) ≈ 0.0014 (header comment).
    string(JSON se_len LENGTH "${OUT}" std_errors)
    string(JSON se0 GET "${OUT}" std_errors 0)
    if(NOT se_len EQUAL 2 OR se0 LESS 0.0009 OR se0 GREATER 0.002)
      fail("std_errors has ${se_len} values, the first ${se0}; expected 2, about 0.0014")
    endif()
    string(JSON ts_type TYPE "${OUT}" sample_time)
    if(NOT ts_type STREQUAL "NULL")
      fail("sample_time is ${ts_type} without --fs, expected null")
    endif()
  endif()
endif()

# --- --fs: the sample time in the JSON; --progress: the steps on stderr -------------------------
run(0 --data ${good} --model fir --nb 2 --nk 0 --fs 4000 --json --progress)
if(NOT RUN_FAILED)
  string(JSON ts GET "${OUT}" sample_time)
  if(NOT ts EQUAL 0.00025)
    fail("sample_time = ${ts} with --fs 4000, expected 0.00025")
  endif()
  string(FIND "${ERR}" "fitting fir to 400 samples" at)
  if(at LESS 0)
    fail("--progress wrote no progress to stderr: ${ERR}")
  endif()
endif()

# --- success: the readable summary labels both fits ---------------------------------------------
run(0 --data ${good} --model arx --na 1 --nb 2 --nk 0 --intercept)
if(NOT RUN_FAILED)
  foreach(label "fit (simulation from u alone)" "fit (one-step-ahead prediction)" "noise variance" "AIC"
                "condition number" "whiteness" "independence" "A(q) = " "B(q) = " "intercept = ")
    string(FIND "${OUT}" "${label}" at)
    if(at LESS 0)
      fail("the summary lacks '${label}':\n${OUT}")
    endif()
  endforeach()
endif()

run(0 --help)
string(FIND "${OUT}" "usage: magctl-identify" at)
if(at LESS 0)
  fail("--help prints no usage")
endif()

# --- usage errors: exit 2 ---------------------------------------------------------------------
foreach(case
    "--data;${good};--model;fir;--nb;2;--nk;0;--bogus"
    "--data;${good};--model;fir;--nb;2;--nk"
    "--data;${good};--model;fir;--nb;two;--nk;0"
    "--data;${good};--model;fir;--nb;2x;--nk;0"
    "--data;${good};--model;fir;--nb;0;--nk;0"
    "--data;${good};--model;fir;--nb;99999999999;--nk;0"
    "--data;${good};--model;fir;--nb;2;--nk;-1"
    "--data;${good};--model;fir;--nb;2;--nk;0;--na;2"
    "--data;${good};--model;arx;--nb;2;--nk;0"
    "--data;${good};--model;tf;--nb;2;--nk;0"
    "--model;fir;--nb;2;--nk;0"
    "--data;${good};--nb;2;--nk;0"
    "--data;${good};--model;fir;--nb;2;--nk;0;--json=yes"
    "--data;${good};--model;fir;--nb;2;--nb;3;--nk;0"
    "--data;${good};--model;fir;--nb;2;--nk;0;extra"
    "--data;${good};--model;oe;--nb;2;--nk;0;--diff;9"
    "--data;${good};--model;fir;--nb;2;--nk;0;--fs;0"
    "--data;${good};--model;fir;--nb;2;--nk;0;--fs;fast"
    "--data;${good};--model;fir;--nb;2;--nk;0;--criterion;bic"
    "--data;${good};--model;fir;--nb;2;--nk;0;--select;--criterion;mdl")
  run(2 ${case})
  string(FIND "${ERR}" "usage: magctl-identify" at)
  if(at LESS 0)
    fail("usage error without usage text for '${case}': ${ERR}")
  endif()
endforeach()

# --- bad data: exit 1, message names file, line and column ---------------------------------------
file(WRITE ${WORK}/bad_number.csv "u,y\n1,2\n3,x4\n")
run(1 --data ${WORK}/bad_number.csv --model fir --nb 1 --nk 0)
string(FIND "${ERR}" "${WORK}/bad_number.csv:3:3: column 'y': 'x4' is not a number" at)
if(at LESS 0)
  fail("bad number: message does not name file:line:column: ${ERR}")
endif()

file(WRITE ${WORK}/inf.csv "u,y\n1,2\n3,inf\n")
run(1 --data ${WORK}/inf.csv --model fir --nb 1 --nk 0)
string(FIND "${ERR}" "${WORK}/inf.csv:3:3: column 'y': 'inf' is not a finite number" at)
if(at LESS 0)
  fail("inf: message does not name file:line:column: ${ERR}")
endif()

file(WRITE ${WORK}/ragged.csv "u,y\n1,2\n3\n")
run(1 --data ${WORK}/ragged.csv --model fir --nb 1 --nk 0)
string(FIND "${ERR}" "${WORK}/ragged.csv:3:2: row has 1 fields" at)
if(at LESS 0)
  fail("ragged row: ${ERR}")
endif()

run(1 --data ${good} --model fir --nb 1 --nk 0 --input-col volts)
string(FIND "${ERR}" "${good}:1:1: no column 'volts' in the header (columns: u, y)" at)
if(at LESS 0)
  fail("missing column: ${ERR}")
endif()

file(WRITE ${WORK}/empty.csv "")
run(1 --data ${WORK}/empty.csv --model fir --nb 1 --nk 0)
string(FIND "${ERR}" "${WORK}/empty.csv:1:1: empty file" at)
if(at LESS 0)
  fail("empty file: ${ERR}")
endif()

run(1 --data ${WORK}/does_not_exist.csv --model fir --nb 1 --nk 0)
string(FIND "${ERR}" "${WORK}/does_not_exist.csv: cannot open" at)
if(at LESS 0)
  fail("missing file: ${ERR}")
endif()

# Too few rows for the orders: an identification failure naming the file and its data lines.
file(WRITE ${WORK}/short.csv "u,y\n1,2\n2,3\n4,1\n")
run(1 --data ${WORK}/short.csv --model arx --na 2 --nb 2 --nk 1)
string(FIND "${ERR}" "${WORK}/short.csv: 3 data rows (lines 2-4): insufficient data" at)
if(at LESS 0)
  fail("too few rows: ${ERR}")
endif()

# A constant input excites nothing.
file(WRITE ${WORK}/constant.csv "u,y\n1,2\n1,3\n1,1\n1,2\n1,2\n1,3\n1,1\n1,2\n1,2\n1,3\n1,1\n1,2\n")
run(1 --data ${WORK}/constant.csv --model fir --nb 1 --nk 0 --intercept)
string(FIND "${ERR}" "rank deficient" at)
if(at LESS 0)
  fail("constant input: ${ERR}")
endif()

# A stdout that cannot be written (a full disk): exit 1 with a message, not a silent 0.
execute_process(COMMAND ${IDENTIFY} --data ${good} --model fir --nb 2 --nk 0 --json
  OUTPUT_FILE /dev/full RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 1)
  fail("--json > /dev/full: exit ${rc}, expected 1 (${err})")
endif()
string(FIND "${err}" "stdout" at)
if(at LESS 0)
  fail("--json > /dev/full: no message: ${err}")
endif()

# A sample rate whose sample time is not a number to print: a usage error.
run(2 --data ${good} --model fir --nb 2 --nk 0 --fs 1e-320)
string(FIND "${ERR}" "--fs 1e-320" at)
if(at LESS 0)
  fail("--fs 1e-320: ${ERR}")
endif()

# Input that is not CSV text: a line longer than 1 MiB (/dev/zero has no line end) is refused
# at FILE:LINE, memory bounded by the limit.
run(1 --data /dev/zero --model fir --nb 2 --nk 0)
string(FIND "${ERR}" "/dev/zero:1:1: line longer than" at)
if(at LESS 0)
  fail("--data /dev/zero: ${ERR}")
endif()

if(failures GREATER 0)
  message(FATAL_ERROR "${failures} check(s) failed")
endif()
message(STATUS "identify_cli: all checks passed")
