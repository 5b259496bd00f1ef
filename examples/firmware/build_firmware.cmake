# Generates the replay data and the offline controller design with the host program, then
# configures and builds both firmware images with the arm-none-eabi toolchain (MinSizeRel: -Os).
set(generated ${BIN}/generated)
file(MAKE_DIRECTORY ${generated})
foreach(mode data design)
  if(mode STREQUAL "data")
    set(header ${generated}/replay_data.hpp)
  else()
    set(header ${generated}/thesis_design.hpp)
  endif()
  execute_process(COMMAND ${HOST} ${mode} ${header} RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "magctl-firmware-host ${mode} failed (${rc})")
  endif()
endforeach()
# The commissioned controller (COMMISSIONED_DIR and the rest are passed when the host build has
# magctl-commission and magctl-track): its header was emitted at build time; a 0.5 s run of the
# committed controller file on the simulated Terfenol-D rig (magctl-track --trace, the reference
# it was commissioned for) becomes the replay sequence of its replay image.
set(commissioned_options "")
set(commissioned_targets "")
if(COMMISSIONED_DIR)
  file(WRITE ${BIN}/commissioned-reference.json "{\"type\": \"sine\", \"amplitude_um\": 20, \"frequency_hz\": 50}\n")
  execute_process(COMMAND ${TRACK} --rig sim:${RIG} --controller ${COMMISSIONED_JSON} --reference ${BIN}/commissioned-reference.json
                          --duration 0.5 --trace ${BIN}/commissioned-trace.csv RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "magctl-track on the commissioned controller failed (${rc})")
  endif()
  execute_process(COMMAND ${COMMISSIONED_HOST} data ${BIN}/commissioned-trace.csv ${generated}/commissioned_replay.hpp
                  RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "magctl-firmware-commissioned-host data failed (${rc})")
  endif()
  set(commissioned_options -DMAGCTL_COMMISSIONED_DIR=${COMMISSIONED_DIR})
  set(commissioned_targets magctl-firmware-commissioned.elf magctl-firmware-commissioned-replay.elf)
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SRC} -B ${BIN}
    -DCMAKE_TOOLCHAIN_FILE=${SRC}/toolchain-arm-none-eabi.cmake -DCMAKE_BUILD_TYPE=MinSizeRel
    -DMAGCTL_ROOT=${ROOT} -DEIGEN3_INCLUDE_DIR=${EIGEN} -DMAGCTL_GENERATED_DIR=${generated} ${commissioned_options}
    RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "firmware configure failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${BIN} --target magctl-firmware.elf magctl-firmware-replay.elf magctl-firmware-production-replay.elf
                        ${commissioned_targets}
                RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "firmware build failed (${rc})")
endif()
