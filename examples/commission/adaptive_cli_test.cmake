# The adaptive controller file (magctl-commission --adaptive) against the fixed one, on the
# simulated Terfenol-D rig, 20 um at 50 Hz about 10 um (room for the rod's expansion):
#  (a) the rod warming by about 38 K in 60 s, and with the ambient 10 K warmer from 30 s: both
#      files hold every 1 s window after 3 s at <= 0.5 %;
#  (b) the actuator's gain three times the commissioned one (perturb gain 2.0): the fixed memory
#      ends above 2 % (its loop gain is beyond what its check covered), the adaptive one
#      re-scales by about 1/3 and holds <= 0.5 %;
#  (c) four times (perturb gain 3.0): the estimate leaves the plausible range (x 4), the adaptive
#      controller keeps its last good scale and says so.
# -DCOMMISSION=… -DTRACK=… -DRIGS=<dir> -DWORK=<dir>
file(REMOVE_RECURSE ${WORK})
file(MAKE_DIRECTORY ${WORK})
set(ref "{\"type\": \"sine\", \"amplitude_um\": 20, \"frequency_hz\": 50, \"offset_um\": 10}")
file(WRITE ${WORK}/spec.json "{\"references\": [${ref}]}\n")
file(WRITE ${WORK}/ref.json "${ref}\n")
foreach(kind IN ITEMS fixed adaptive)
  set(flag "")
  if(kind STREQUAL "adaptive")
    set(flag --adaptive)
  endif()
  execute_process(COMMAND ${COMMISSION} --rig sim:${RIGS}/terfenol.json --spec ${WORK}/spec.json --out ${WORK}/${kind} ${flag}
                  RESULT_VARIABLE st OUTPUT_VARIABLE out ERROR_VARIABLE err TIMEOUT 300)
  if(NOT st EQUAL 0)
    message(FATAL_ERROR "magctl-commission ${flag} exited ${st}:\n${out}${err}")
  endif()
endforeach()

file(READ ${RIGS}/terfenol.json rig)
string(JSON warm SET "${rig}" plant "{\"type\": \"jiles_atherton\", \"thermal\": {\"heat_capacity\": 20}}")
file(WRITE ${WORK}/warm.json "${warm}")
string(JSON warm_amb SET "${rig}" plant
       "{\"type\": \"jiles_atherton\", \"thermal\": {\"heat_capacity\": 20, \"ambient_steps\": [{\"time_s\": 30, \"temperature\": 30}]}}")
file(WRITE ${WORK}/warm-ambient.json "${warm_amb}")
foreach(g IN ITEMS 2.0 3.0)
  string(JSON strong SET "${rig}" plant "{\"type\": \"jiles_atherton\", \"perturb\": {\"gain\": ${g}}}")
  file(WRITE ${WORK}/gain-${g}.json "${strong}")
endforeach()

# run(RIG KIND SECONDS): sets worst (the largest per-second RMS % after 3 s) and doc (the JSON).
macro(run rig kind seconds)
  execute_process(COMMAND ${TRACK} --rig sim:${WORK}/${rig}.json --controller ${WORK}/${kind}/controller.json
                          --reference ${WORK}/ref.json --duration ${seconds} --json
                  RESULT_VARIABLE st OUTPUT_VARIABLE doc ERROR_VARIABLE err TIMEOUT 300)
  if(NOT st EQUAL 0)
    message(FATAL_ERROR "magctl-track ${kind} on ${rig} exited ${st}:\n${doc}${err}")
  endif()
  string(JSON n LENGTH "${doc}" per_second_rms_percent)
  set(worst 0)
  math(EXPR last "${n} - 1")
  foreach(i RANGE 3 ${last})
    string(JSON v GET "${doc}" per_second_rms_percent ${i})
    if(v GREATER worst)
      set(worst ${v})
    endif()
  endforeach()
  message(STATUS "${kind} on ${rig}: worst 1 s window after 3 s ${worst} %")
endmacro()

foreach(rig IN ITEMS warm warm-ambient)
  foreach(kind IN ITEMS fixed adaptive)
    run(${rig} ${kind} 60)
    if(worst GREATER 0.5)
      message(FATAL_ERROR "${kind} on ${rig}: a 1 s window at ${worst} % > 0.5 %")
    endif()
  endforeach()
endforeach()

run(gain-2.0 fixed 20)
if(NOT worst GREATER 2)
  message(FATAL_ERROR "fixed on three times the gain: ${worst} %, expected the memory's check to be exceeded (> 2 %)")
endif()
run(gain-2.0 adaptive 20)
if(worst GREATER 0.5)
  message(FATAL_ERROR "adaptive on three times the gain: a 1 s window at ${worst} % > 0.5 %")
endif()
string(JSON scale GET "${doc}" adaptation gain_scale)
if(scale GREATER 0.45 OR scale LESS 0.25)
  message(FATAL_ERROR "adaptive on three times the gain: scale ${scale}, expected about 1/3 (0.25 … 0.45)")
endif()

run(gain-3.0 adaptive 20)
string(JSON implausible GET "${doc}" adaptation implausible)
if(NOT implausible)
  message(FATAL_ERROR "adaptive on four times the gain: the estimate (beyond x 4) was not flagged implausible")
endif()
