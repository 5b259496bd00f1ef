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

  # The commissioned controller (docs/firmware.md, "A commissioned controller"): the header that
  # magctl-commission --emit-header made of commissioned/controller.json, in
  # MAGCTL_COMMISSIONED_DIR; its replay sequence commissioned_replay.hpp in MAGCTL_GENERATED_DIR.
  # No fused multiply-adds, so that the image computes what the host's float build computes.
  set(MAGCTL_COMMISSIONED_DIR "" CACHE PATH "folder holding commissioned_controller.hpp (magctl-commission --emit-header)")
  if(MAGCTL_COMMISSIONED_DIR)
    add_library(fw_commissioned INTERFACE)
    target_link_libraries(fw_commissioned INTERFACE fw_common)
    target_include_directories(fw_commissioned INTERFACE ${MAGCTL_COMMISSIONED_DIR})
    target_compile_definitions(fw_commissioned INTERFACE MAGCTL_TERSE_ERRORS)
    target_compile_options(fw_commissioned INTERFACE -ffp-contract=off)
    set(fw_commissioned_sources commissioned.cpp lean_runtime.cpp startup.cpp no_heap.cpp)
    add_executable(magctl-firmware-commissioned.elf ${fw_commissioned_sources})
    target_link_libraries(magctl-firmware-commissioned.elf PRIVATE fw_commissioned)
    target_link_options(magctl-firmware-commissioned.elf PRIVATE -Wl,-Map=magctl-firmware-commissioned.map)
    add_executable(magctl-firmware-commissioned-replay.elf ${fw_commissioned_sources})
    target_link_libraries(magctl-firmware-commissioned-replay.elf PRIVATE fw_commissioned)
    target_compile_definitions(magctl-firmware-commissioned-replay.elf PRIVATE FIRMWARE_COMMISSIONED_REPLAY)
    add_executable(commissioned-heap-probe.elf EXCLUDE_FROM_ALL ${fw_commissioned_sources} heap_probe.cpp)
    target_link_libraries(commissioned-heap-probe.elf PRIVATE fw_commissioned)
  endif()
  return()
endif()

add_executable(magctl-firmware-host firmware_host.cpp)
target_link_libraries(magctl-firmware-host PRIVATE magctl::magctl magctl_warnings)

# The commissioned controller's host side (needs magctl-commission and magctl-track, i.e. the
# io layer): its header, emitted from the committed controller file at build time, and the host
# program that makes the replay sequence and compares the image with its own float run. Built
# with magctl-firmware-host, which the firmware tests need anyway.
set(fw_commissioned_args "")
if(TARGET magctl-commission AND TARGET magctl-track)
  set(fw_commissioned_dir ${CMAKE_CURRENT_BINARY_DIR}/commissioned)
  set(fw_commissioned_json ${CMAKE_CURRENT_SOURCE_DIR}/commissioned/controller.json)
  add_custom_command(OUTPUT ${fw_commissioned_dir}/commissioned_controller.hpp
    COMMAND ${CMAKE_COMMAND} -E make_directory ${fw_commissioned_dir}
    COMMAND magctl-commission --emit-header ${fw_commissioned_dir}/commissioned_controller.hpp ${fw_commissioned_json}
    DEPENDS magctl-commission ${fw_commissioned_json}
    COMMENT "magctl-commission --emit-header commissioned_controller.hpp" VERBATIM)
  add_executable(magctl-firmware-commissioned-host commissioned_host.cpp ${fw_commissioned_dir}/commissioned_controller.hpp)
  target_include_directories(magctl-firmware-commissioned-host PRIVATE ${fw_commissioned_dir})
  target_link_libraries(magctl-firmware-commissioned-host PRIVATE magctl::magctl magctl_warnings)
  target_compile_options(magctl-firmware-commissioned-host PRIVATE -ffp-contract=off)  # as the image
  add_dependencies(magctl-firmware-commissioned-host magctl-track)
  add_dependencies(magctl-firmware-host magctl-firmware-commissioned-host)
  set(fw_commissioned_args -DCOMMISSIONED_DIR=${fw_commissioned_dir} -DCOMMISSIONED_JSON=${fw_commissioned_json}
      -DCOMMISSIONED_HOST=$<TARGET_FILE:magctl-firmware-commissioned-host> -DTRACK=$<TARGET_FILE:magctl-track>
      -DRIG=${PROJECT_SOURCE_DIR}/examples/commission/rigs/terfenol.json)
endif()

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
if(fw_commissioned_args)
  add_test(NAME firmware_emit_header_refuses
    COMMAND ${CMAKE_COMMAND} -DCOMMISSION=$<TARGET_FILE:magctl-commission> -DJSON=${fw_commissioned_json}
            -DWORK=${CMAKE_CURRENT_BINARY_DIR}/emit_header_work -P ${CMAKE_CURRENT_SOURCE_DIR}/emit_header_test.cmake)
endif()
find_program(MAGCTL_ARM_GXX arm-none-eabi-g++)
find_program(MAGCTL_QEMU_ARM qemu-system-arm)
if(NOT MAGCTL_ARM_GXX)
  message(STATUS "magctl: arm-none-eabi-g++ not found: the firmware tests are not registered (scripts/setup.sh test installs it)")
  return()
endif()
get_target_property(eigen_dirs Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
list(GET eigen_dirs 0 eigen_dir)
set(fw_bin ${CMAKE_CURRENT_BINARY_DIR}/arm)
add_test(NAME firmware_build
  COMMAND ${CMAKE_COMMAND} -DHOST=$<TARGET_FILE:magctl-firmware-host> -DSRC=${CMAKE_CURRENT_SOURCE_DIR}
          -DBIN=${fw_bin} -DROOT=${PROJECT_SOURCE_DIR} -DEIGEN=${eigen_dir} ${fw_commissioned_args}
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
if(fw_commissioned_args)  # the commissioned image (built by firmware_build when the host has the io layer)
  add_test(NAME firmware_commissioned_size
    COMMAND ${PROJECT_SOURCE_DIR}/scripts/firmware-size.sh ${fw_bin}/magctl-firmware-commissioned.elf
            ${fw_bin}/magctl-firmware-commissioned-replay.elf)
  # The script's flash budget and heap check apply; its 1 KiB step limit is the thesis image's
  # (the learning controller's step is reported, docs/firmware.md), so the verdict is read here.
  set_tests_properties(firmware_commissioned_size PROPERTIES FIXTURES_REQUIRED fw_image
    PASS_REGULAR_EXPRESSION "flash within the 8192 B target"
    FAIL_REGULAR_EXPRESSION "heap or exception support is linked;over the 8192 B target;step not found")
  add_test(NAME firmware_commissioned_refuses_heap COMMAND ${CMAKE_COMMAND} --build ${fw_bin} --target commissioned-heap-probe.elf)
  set_tests_properties(firmware_commissioned_refuses_heap PROPERTIES FIXTURES_REQUIRED fw_image
    PASS_REGULAR_EXPRESSION "undefined reference to .magctl_firmware_forbids_the_heap")
  if(MAGCTL_QEMU_ARM)
    add_test(NAME firmware_commissioned_qemu_matches_host
      COMMAND sh -c "timeout 60 ${MAGCTL_QEMU_ARM} -M mps2-an386 -nographic -monitor none -semihosting-config enable=on,target=native -kernel ${fw_bin}/magctl-firmware-commissioned-replay.elf > ${fw_bin}/qemu-commissioned-output.txt 2>&1 && $<TARGET_FILE:magctl-firmware-commissioned-host> compare ${fw_bin}/commissioned-trace.csv ${fw_bin}/qemu-commissioned-output.txt")
    set_tests_properties(firmware_commissioned_qemu_matches_host PROPERTIES FIXTURES_REQUIRED fw_image TIMEOUT 120)
  endif()
endif()
