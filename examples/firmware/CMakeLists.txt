# The firmware example has two roles.
# - Cross build (configured with toolchain-arm-none-eabi.cmake): two Cortex-M4F images and two
#   probes that must not link (heap, exceptions).
#   magctl-firmware.elf         production-shaped: controller built at boot from constants
#                               designed offline, SysTick reads the A/D and writes the D/A;
#                               MAGCTL_TERSE_ERRORS. Linked and sized (≤ 8 KiB flash), not run.
#   magctl-firmware-production-replay.elf  the production image with the A/D replaced by the
#                               recorded sequence: run under QEMU, compared with the host.
#   magctl-firmware-replay.elf  designs the controller on the target and replays a recorded
#                               sequence in its SysTick handler; run under QEMU, compared with
#                               the host. Default library configuration; size for information.
#   heap-probe.elf, throw-probe.elf   the production image plus one heap use / one throw.
# - Host build (part of the normal build through examples/): magctl-firmware-host, and ctest
#   tests that cross-build the images, check the production image's size and its refusal of
#   heap/exceptions, and run the replay image under QEMU (mps2-an386) against the host's float
#   and double builds.
if(CMAKE_SOURCE_DIR STREQUAL CMAKE_CURRENT_SOURCE_DIR)  # configured on its own: the images
  cmake_minimum_required(VERSION 3.25)
  project(magctl_firmware LANGUAGES CXX)
  if(NOT CMAKE_CROSSCOMPILING)
    message(FATAL_ERROR "configure the firmware with -DCMAKE_TOOLCHAIN_FILE=toolchain-arm-none-eabi.cmake")
  endif()
  set(MAGCTL_ROOT "" CACHE PATH "magctl source tree")
  set(EIGEN3_INCLUDE_DIR "/usr/include/eigen3" CACHE PATH "Eigen headers")
  set(MAGCTL_GENERATED_DIR "" CACHE PATH
      "folder holding replay_data.hpp and thesis_design.hpp (magctl-firmware-host data / design)")
  foreach(generated replay_data.hpp thesis_design.hpp)
    if(NOT EXISTS ${MAGCTL_GENERATED_DIR}/${generated})
      message(FATAL_ERROR "${MAGCTL_GENERATED_DIR}/${generated} is missing: set MAGCTL_GENERATED_DIR to the folder "
                          "where magctl-firmware-host data/design wrote it")
    endif()
  endforeach()
  set(CMAKE_CXX_STANDARD 20)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)

  add_library(fw_common INTERFACE)
  target_include_directories(fw_common INTERFACE ${MAGCTL_ROOT}/include ${CMAKE_CURRENT_SOURCE_DIR})
  target_include_directories(fw_common SYSTEM INTERFACE ${EIGEN3_INCLUDE_DIR})
  target_include_directories(fw_common INTERFACE ${MAGCTL_GENERATED_DIR})
  target_compile_options(fw_common INTERFACE -Wall -Wextra -Wpedantic -Werror)
  target_link_options(fw_common INTERFACE -T${CMAKE_CURRENT_SOURCE_DIR}/mps2_an386.ld)

  # The production image's configuration, shared with the probes so that they test it.
  add_library(fw_production INTERFACE)
  target_link_libraries(fw_production INTERFACE fw_common)
  target_compile_definitions(fw_production INTERFACE MAGCTL_TERSE_ERRORS MAGCTL_FLOAT_SPECTRAL)
  set(fw_production_sources production.cpp production_boot.cpp startup.cpp no_heap.cpp)

  add_executable(magctl-firmware.elf ${fw_production_sources})
  target_link_libraries(magctl-firmware.elf PRIVATE fw_production)
  target_link_options(magctl-firmware.elf PRIVATE -Wl,-Map=magctl-firmware.map)

  # The production image stepped on the replay sequence instead of the A/D, run under QEMU.
  add_executable(magctl-firmware-production-replay.elf ${fw_production_sources})
  target_link_libraries(magctl-firmware-production-replay.elf PRIVATE fw_production)
  target_compile_definitions(magctl-firmware-production-replay.elf PRIVATE FIRMWARE_PRODUCTION_REPLAY)

  add_executable(magctl-firmware-replay.elf main.cpp startup.cpp no_heap.cpp)
  target_link_libraries(magctl-firmware-replay.elf PRIVATE fw_common)
  target_link_options(magctl-firmware-replay.elf PRIVATE -Wl,-Map=magctl-firmware-replay.map)

  # The production image built from a design the factories must refuse (magctl-firmware-host
  # bad-design writes it): run by ctest firmware_refuses_bad_design, it must stop at boot.
  add_executable(magctl-firmware-bad-design.elf EXCLUDE_FROM_ALL ${fw_production_sources})
  target_include_directories(magctl-firmware-bad-design.elf BEFORE PRIVATE ${MAGCTL_GENERATED_DIR}/bad-design)
  target_link_libraries(magctl-firmware-bad-design.elf PRIVATE fw_production)

  add_executable(heap-probe.elf EXCLUDE_FROM_ALL ${fw_production_sources} heap_probe.cpp)
  target_link_libraries(heap-probe.elf PRIVATE fw_production)
  add_executable(throw-probe.elf EXCLUDE_FROM_ALL ${fw_production_sources} throw_probe.cpp)
  target_link_libraries(throw-probe.elf PRIVATE fw_production)
  set_source_files_properties(throw_probe.cpp PROPERTIES COMPILE_OPTIONS "-fexceptions")
  return()
endif()

add_executable(magctl-firmware-host firmware_host.cpp)
target_link_libraries(magctl-firmware-host PRIVATE magctl::magctl magctl_warnings)

if(NOT MAGCTL_BUILD_TESTS)
  return()
endif()
# The MAGCTL_TERSE_ERRORS paths of core/error.hpp and core/spectral.hpp on the host (the
# production image uses them). A program of its own: the macro must be the same in every
# translation unit. Built with the host program, which the firmware tests need anyway.
add_executable(magctl-firmware-terse-test terse_test.cpp)
target_link_libraries(magctl-firmware-terse-test PRIVATE magctl::magctl magctl_warnings)
target_compile_definitions(magctl-firmware-terse-test PRIVATE MAGCTL_TERSE_ERRORS MAGCTL_FLOAT_SPECTRAL)
add_dependencies(magctl-firmware-host magctl-firmware-terse-test)
add_test(NAME firmware_terse_errors COMMAND magctl-firmware-terse-test)
find_program(MAGCTL_ARM_GXX arm-none-eabi-g++)
find_program(MAGCTL_QEMU_ARM qemu-system-arm)
if(NOT MAGCTL_ARM_GXX)
  message(WARNING "arm-none-eabi-g++ not found: the firmware tests are not registered (scripts/setup.sh test installs it)")
  return()
endif()
get_target_property(eigen_dirs Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
list(GET eigen_dirs 0 eigen_dir)
set(fw_bin ${CMAKE_CURRENT_BINARY_DIR}/arm)
add_test(NAME firmware_build
  COMMAND ${CMAKE_COMMAND} -DHOST=$<TARGET_FILE:magctl-firmware-host> -DSRC=${CMAKE_CURRENT_SOURCE_DIR}
          -DBIN=${fw_bin} -DROOT=${PROJECT_SOURCE_DIR} -DEIGEN=${eigen_dir}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/build_firmware.cmake)
set_tests_properties(firmware_build PROPERTIES FIXTURES_SETUP fw_image TIMEOUT 600)
add_test(NAME firmware_refuses_heap COMMAND ${CMAKE_COMMAND} --build ${fw_bin} --target heap-probe.elf)
set_tests_properties(firmware_refuses_heap PROPERTIES FIXTURES_REQUIRED fw_image
  PASS_REGULAR_EXPRESSION "undefined reference to .magctl_firmware_forbids_the_heap")
add_test(NAME firmware_refuses_exceptions COMMAND ${CMAKE_COMMAND} --build ${fw_bin} --target throw-probe.elf)
set_tests_properties(firmware_refuses_exceptions PROPERTIES FIXTURES_REQUIRED fw_image
  PASS_REGULAR_EXPRESSION "undefined reference to .magctl_firmware_forbids_exceptions")
add_test(NAME firmware_size COMMAND ${PROJECT_SOURCE_DIR}/scripts/firmware-size.sh ${fw_bin}/magctl-firmware.elf
                                    ${fw_bin}/magctl-firmware-replay.elf)
set_tests_properties(firmware_size PROPERTIES FIXTURES_REQUIRED fw_image)
if(MAGCTL_QEMU_ARM)
  add_test(NAME firmware_qemu_matches_host
    COMMAND sh -c "timeout 60 ${MAGCTL_QEMU_ARM} -M mps2-an386 -nographic -monitor none -semihosting-config enable=on,target=native -kernel ${fw_bin}/magctl-firmware-replay.elf > ${fw_bin}/qemu-output.txt 2>&1 && $<TARGET_FILE:magctl-firmware-host> compare ${fw_bin}/qemu-output.txt")
  set_tests_properties(firmware_qemu_matches_host PROPERTIES FIXTURES_REQUIRED fw_image TIMEOUT 120)
  add_test(NAME firmware_production_qemu_matches_host
    COMMAND sh -c "timeout 60 ${MAGCTL_QEMU_ARM} -M mps2-an386 -nographic -monitor none -semihosting-config enable=on,target=native -kernel ${fw_bin}/magctl-firmware-production-replay.elf > ${fw_bin}/qemu-production-output.txt 2>&1 && $<TARGET_FILE:magctl-firmware-host> compare ${fw_bin}/qemu-production-output.txt")
  set_tests_properties(firmware_production_qemu_matches_host PROPERTIES FIXTURES_REQUIRED fw_image TIMEOUT 120)
  add_test(NAME firmware_refuses_bad_design
    COMMAND ${CMAKE_COMMAND} -DHOST=$<TARGET_FILE:magctl-firmware-host> -DBIN=${fw_bin} -DQEMU=${MAGCTL_QEMU_ARM}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/refuse_bad_design.cmake)
  set_tests_properties(firmware_refuses_bad_design PROPERTIES FIXTURES_REQUIRED fw_image TIMEOUT 600)
endif()
