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
execute_process(COMMAND ${CMAKE_COMMAND} -S ${SRC} -B ${BIN}
    -DCMAKE_TOOLCHAIN_FILE=${SRC}/toolchain-arm-none-eabi.cmake -DCMAKE_BUILD_TYPE=MinSizeRel
    -DMAGCTL_ROOT=${ROOT} -DEIGEN3_INCLUDE_DIR=${EIGEN} -DMAGCTL_GENERATED_DIR=${generated}
    RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "firmware configure failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${BIN} --target magctl-firmware.elf magctl-firmware-replay.elf magctl-firmware-production-replay.elf
                RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "firmware build failed (${rc})")
endif()
