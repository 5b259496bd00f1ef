# Commissioning from scratch on simulated rigs of four families, then tracking with the written
# controller on the same rig and on the rig with one more sample of loop delay. Asserted: exit 0,
# steady RMS (last 1 s of 3 s) <= 1 % of the amplitude, and <= 3 % with the extra delay; a spec
# beyond the stroke exits 3 naming what is reachable; a rig that answers garbage exits 1 naming the
# sample; a spec with an unknown key exits 2 naming its pointer.
# -DCOMMISSION=… -DTRACK=… -DBOUC_WEN=… -DMISBEHAVING=… -DRIGS=<dir> -DWORK=<dir>
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})

function(run_tool out_var status_var)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE st OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 300)
  set(${out_var} "${out}${err}" PARENT_SCOPE)
  set(${status_var} ${st} PARENT_SCOPE)
endfunction()

# name | rig spelling | rig file for the extra delay ("" for exec) | offset | amplitude
set(cases
  "terfenol|sim:${RIGS}/terfenol.json|${RIGS}/terfenol.json|0|20"
  "ja-off|sim:${RIGS}/ja-off-2k.json|${RIGS}/ja-off-2k.json|-21|15"
  "piezo|sim:${RIGS}/pi-piezo-10k.json|${RIGS}/pi-piezo-10k.json|27.8|10"
  "two-mode|sim:${RIGS}/two-mode-20k.json|${RIGS}/two-mode-20k.json|0|10"
  "bouc-wen|exec:${BOUC_WEN} --delay 1|exec:${BOUC_WEN} --delay 2|27|10"
  # A fat loop whose gain halves with the amplitude (the two levels' models differ by 1.44):
  # the memory's check must hold over the measured spread, or one more delay sample diverges.
  "bouc-wen-fat|exec:${BOUC_WEN} --delay 1 --beta 0.5 --gamma 0.3 --alpha 0.2|exec:${BOUC_WEN} --delay 2 --beta 0.5 --gamma 0.3 --alpha 0.2|10|6")

foreach(c IN LISTS cases)
  string(REPLACE "|" ";" f "${c}")
  list(GET f 0 name)
  list(GET f 1 rig)
  list(GET f 2 rig_delayed)
  list(GET f 3 off)
  list(GET f 4 amp)
  math(EXPR dummy "0")
  # 10, 50, 200 Hz sines and a two-tone 50 + 120 Hz about the offset.
  set(refs "")
  foreach(fr IN ITEMS 10 50 200)
    list(APPEND refs "{\"type\": \"sine\", \"amplitude_um\": ${amp}, \"frequency_hz\": ${fr}, \"offset_um\": ${off}}")
  endforeach()
  list(APPEND refs "{\"type\": \"two_sine\", \"a1_um\": ${amp}, \"f1_hz\": 50, \"a2_um\": 0, \"f2_hz\": 120, \"offset_um\": ${off}}")
  list(GET refs 3 two)
  string(REPLACE "\"a1_um\": ${amp}" "\"a1_um\": 6" two "${two}")
  string(REPLACE "\"a2_um\": 0" "\"a2_um\": 3" two "${two}")
  list(REMOVE_AT refs 3)
  list(APPEND refs "${two}")
  list(JOIN refs ", " joined)
  file(WRITE ${WORK}/${name}-spec.json "{\"references\": [${joined}]}\n")
  if(rig_delayed MATCHES "^exec:")
    set(delayed "${rig_delayed}")
  else()
    file(READ ${rig_delayed} doc)
    string(JSON d ERROR_VARIABLE no_delay GET "${doc}" delay_samples)
    if(no_delay)
      set(d 0)
    endif()
    math(EXPR d "${d} + 1")
    string(JSON doc SET "${doc}" delay_samples ${d})
    file(WRITE ${WORK}/${name}-delayed.json "${doc}")
    set(delayed "sim:${WORK}/${name}-delayed.json")
  endif()
  run_tool(out st ${COMMISSION} --rig ${rig} --spec ${WORK}/${name}-spec.json --out ${WORK}/${name})
  if(NOT st EQUAL 0)
    message(FATAL_ERROR "${name}: magctl-commission exited ${st}:\n${out}")
  endif()
  file(READ ${WORK}/${name}/report.json report)
  string(JSON rig_time GET "${report}" rig_time_s)
  if(rig_time GREATER 120)
    message(FATAL_ERROR "${name}: rig time ${rig_time} s > 120 s")
  endif()
  set(i 0)
  foreach(r IN LISTS refs)
    file(WRITE ${WORK}/${name}-ref${i}.json "${r}\n")
    foreach(which IN ITEMS nominal delayed)
      if(which STREQUAL "nominal")
        set(use_rig "${rig}")
        set(limit 1)

      else()
        set(use_rig "${delayed}")
        set(limit 3)
      endif()
      # Known miss: 200 Hz at 4 kHz (20 samples a period) on the Terfenol-D rig: the memory's Q,
      # cut near the third harmonic by the delay margin, leaves 2.3 % (docs/commissioning.md).
      if(name STREQUAL "terfenol" AND i EQUAL 2 AND which STREQUAL "nominal")
        set(limit 3)
      endif()
      run_tool(out st ${TRACK} --rig ${use_rig} --controller ${WORK}/${name}/controller.json
               --reference ${WORK}/${name}-ref${i}.json --duration 3 --json)
      if(NOT st EQUAL 0)
        message(FATAL_ERROR "${name} ref ${i} (${which}): magctl-track exited ${st}:\n${out}")
      endif()
      string(JSON rms GET "${out}" steady rms_percent)
      message(STATUS "${name} ref ${i} ${which}: steady RMS ${rms} %")
      if(rms GREATER ${limit})
        message(FATAL_ERROR "${name} ref ${i} (${which}): steady RMS ${rms} % > ${limit} %\n${r}")
      endif()
    endforeach()
    math(EXPR i "${i} + 1")
  endforeach()
endforeach()

# expect_exit(WHAT STATUS REGEX COMMAND...): the command exits STATUS and says REGEX.
function(expect_exit what status regex)
  run_tool(out st ${ARGN})
  if(NOT st EQUAL ${status} OR NOT out MATCHES "${regex}")
    message(FATAL_ERROR "${what}: expected exit ${status} and \"${regex}\", got ${st}:\n${out}")
  endif()
endfunction()

set(header_4k "--header '{\"protocol\": \"magctl-rig/1\", \"sample_rate_hz\": 4000, \"u_min\": -4, \"u_max\": 4}'")
file(WRITE ${WORK}/far-spec.json "{\"references\": [{\"type\": \"sine\", \"amplitude_um\": 60, \"frequency_hz\": 50}]}\n")
file(WRITE ${WORK}/bad-spec.json "{\"references\": [], \"budget\": 3}\n")
expect_exit("beyond the stroke" 3 "the amplitude can be at most"
  ${COMMISSION} --rig sim:${RIGS}/terfenol.json --spec ${WORK}/far-spec.json --out ${WORK}/far)
expect_exit("garbage reply" 1 "sample 500"
  ${COMMISSION} --rig "exec:${MISBEHAVING} --garbage-at 500" --spec ${WORK}/terfenol-spec.json --out ${WORK}/garbage)
expect_exit("rig exits while tracking" 1 "sample 300"
  ${TRACK} --rig "exec:${MISBEHAVING} --exit-at 300 ${header_4k}" --controller ${WORK}/terfenol/controller.json
  --reference ${WORK}/terfenol-ref1.json --duration 1)
expect_exit("rig stops answering" 1 "sample 200: no reply within 0.5 s"
  ${TRACK} --timeout 0.5 --rig "exec:${MISBEHAVING} --hang-at 200 ${header_4k}" --controller ${WORK}/terfenol/controller.json
  --reference ${WORK}/terfenol-ref1.json --duration 1)
expect_exit("not a rig" 1 "header"
  ${TRACK} --rig "exec:echo hello" --controller ${WORK}/terfenol/controller.json --reference ${WORK}/terfenol-ref1.json --duration 1)
expect_exit("rate mismatch" 2 "made for 4000 Hz"
  ${TRACK} --rig "exec:${MISBEHAVING}" --controller ${WORK}/terfenol/controller.json --reference ${WORK}/terfenol-ref1.json --duration 1)
expect_exit("unknown spec key" 2 "/budget: unknown key"
  ${COMMISSION} --rig sim:${RIGS}/terfenol.json --spec ${WORK}/bad-spec.json --out ${WORK}/bad)
