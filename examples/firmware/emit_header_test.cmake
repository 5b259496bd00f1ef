# magctl-commission --emit-header: the committed controller file is emitted (exit 0, the sizes
# of its memory period); files it cannot deploy exit 2 naming the JSON pointer; usage errors
# exit 2; an output that cannot be written exits 1.
# -DCOMMISSION=<magctl-commission> -DJSON=<commissioned/controller.json> -DWORK=<dir>
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
file(READ ${JSON} good)

# expect(NAME STATUS REGEX ARGS...): runs magctl-commission --emit-header ARGS.
function(expect name status regex)
  execute_process(COMMAND ${COMMISSION} --emit-header ${ARGN} RESULT_VARIABLE st OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT st STREQUAL "${status}")
    message(FATAL_ERROR "${name}: exit ${st}, expected ${status}:\n${out}${err}")
  endif()
  if(NOT "${out}${err}" MATCHES "${regex}")
    message(FATAL_ERROR "${name}: the output does not match '${regex}':\n${out}${err}")
  endif()
  message(STATUS "${name}: exit ${st}: ${out}${err}")
endfunction()

# variant(NAME JSON-POINTER-AS-MEMBERS VALUE): the good file with one member set.
function(variant name value)
  string(JSON doc SET "${good}" ${ARGN} "${value}")
  file(WRITE ${WORK}/${name}.json "${doc}")
endfunction()

expect(good 0 "LearningController<float, 80, 32, 16>, period 80 samples for 50 Hz" ${WORK}/good.hpp ${JSON})
file(READ ${WORK}/good.hpp header)
foreach(want "static_assert\\(Controller::capacity == 128" "f0 = 50 Hz from /provenance/verification/0/reference"
        "\\.lead = 15," "\\.period = 80\\.0f," "Controller::make\\(params\\)")
  if(NOT header MATCHES "${want}")
    message(FATAL_ERROR "the emitted header lacks '${want}'")
  endif()
endforeach()
expect(period_option 0 "LearningController<float, 100, 32, 16>, period 100 samples for 40 Hz"
       ${WORK}/good40.hpp ${JSON} --period-hz 40)

variant(bad_q "\"x\"" memory q 3)
expect(bad_q 2 "bad_q.json: /memory/q/3: must be a number" ${WORK}/x.hpp ${WORK}/bad_q.json)
variant(unknown_key "1" memory gaurd)
expect(unknown_key 2 "/memory/gaurd: unknown key" ${WORK}/x.hpp ${WORK}/unknown_key.json)
variant(huge_kp "1e300" feedback kp)
expect(huge_kp 2 "/feedback/kp: 1e\\+300 does not fit in a float" ${WORK}/x.hpp ${WORK}/huge_kp.json)
variant(short_q "[0.5, 0.25]" memory q)
expect(short_q 2 "/memory/q: holds 2 taps; the deployed controller's Q has 17" ${WORK}/x.hpp ${WORK}/short_q.json)
variant(no_verification "[]" provenance verification)
expect(no_verification 2 "/provenance/verification/0/reference: absent.*--period-hz" ${WORK}/x.hpp
       ${WORK}/no_verification.json)
variant(two_tone "\"two_sine 6 um at 50 Hz + 3 um at 120 Hz\"" provenance verification 0 reference)
expect(two_tone 2 "not a single-tone reference" ${WORK}/x.hpp ${WORK}/two_tone.json)
expect(two_tone_with_period 0 "period 80 samples for 50 Hz" ${WORK}/two.hpp ${WORK}/two_tone.json --period-hz 50)
expect(period_too_long 2 "/memory/lead: no whole multiple of fs / f0 = 40000 samples" ${WORK}/x.hpp ${JSON} --period-hz 0.1)
file(WRITE ${WORK}/garbage.json "{\"format\": ")
expect(not_json 2 "garbage.json: not valid JSON" ${WORK}/x.hpp ${WORK}/garbage.json)
if(EXISTS ${WORK}/x.hpp)
  message(FATAL_ERROR "a refused file left ${WORK}/x.hpp behind")
endif()

expect(missing_args 2 "needs FILE.hpp and CONTROLLER.json" ${WORK}/x.hpp)
expect(bad_period 2 "--period-hz abc: must be a frequency > 0" ${WORK}/x.hpp ${JSON} --period-hz abc)
expect(same_file 2 "name the same file" ${JSON} ${JSON})
expect(missing_file 2 "cannot open" ${WORK}/x.hpp ${WORK}/none.json)
if(EXISTS /dev/full)
  expect(write_fails 1 "/dev/full: cannot be written" /dev/full ${JSON})
endif()
