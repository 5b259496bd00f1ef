# The DT2823 register adapter, its backends (Linux port I/O, a simulated board, a recording
# wrapper, comedilib) and dt2823-track, which runs the thesis's tracking experiment on them
# through the periodic loop of examples/rt (docs/dt2823.md).
if(NOT CMAKE_SYSTEM_NAME STREQUAL "Linux")
  message(STATUS "magctl: examples/dt2823 needs Linux (the periodic loop of examples/rt); not built")
  return()
endif()
find_package(Threads REQUIRED)
add_library(magctl_dt2823 INTERFACE)
target_link_libraries(magctl_dt2823 INTERFACE magctl::magctl Threads::Threads)
target_include_directories(magctl_dt2823 INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/..)

find_library(MAGCTL_COMEDI_LIBRARY comedi)
find_path(MAGCTL_COMEDI_INCLUDE comedilib.h)
if(MAGCTL_COMEDI_LIBRARY AND MAGCTL_COMEDI_INCLUDE)
  target_compile_definitions(magctl_dt2823 INTERFACE DT2823_HAS_COMEDI=1)
  target_include_directories(magctl_dt2823 SYSTEM INTERFACE ${MAGCTL_COMEDI_INCLUDE})
  target_link_libraries(magctl_dt2823 INTERFACE ${MAGCTL_COMEDI_LIBRARY} m)
  set(dt2823_comedi ON)
else()
  message(STATUS "magctl: comedilib not found; dt2823-track is built without --comedi")
  target_compile_definitions(magctl_dt2823 INTERFACE DT2823_HAS_COMEDI=0)
  set(dt2823_comedi OFF)
endif()

add_executable(dt2823-track dt2823_track.cpp)
target_link_libraries(dt2823-track PRIVATE magctl_dt2823 magctl_warnings)

if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main)
  set(dt2823_test_sources board_test.cpp track_test.cpp safety_test.cpp)
  if(dt2823_comedi)
    list(APPEND dt2823_test_sources comedi_test.cpp)
  endif()
  add_executable(test_examples_dt2823 ${dt2823_test_sources})
  target_link_libraries(test_examples_dt2823 PRIVATE magctl_catch_main magctl_dt2823 magctl_warnings)
  # support/check.hpp and support/ident_allocations.hpp (the counting malloc of the no-heap test).
  target_include_directories(test_examples_dt2823 PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  add_test(NAME test_examples_dt2823 COMMAND test_examples_dt2823)
  set_tests_properties(test_examples_dt2823 PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

  # The program as a user runs it.
  add_test(NAME dt2823_track_sim_smc
           COMMAND dt2823-track --sim --plant linear --fast --duration 0.5 --out ${CMAKE_CURRENT_BINARY_DIR}/smc.csv)
  set_tests_properties(dt2823_track_sim_smc PROPERTIES
                       PASS_REGULAR_EXPRESSION "2000 of 2000 ticks.*RMS error 0\\.0[0-9]+ um.*D/A on exit: 0\\.000000 V")
  add_test(NAME dt2823_track_sim_pid COMMAND dt2823-track --controller pid --plant linear --fast --duration 0.5)
  set_tests_properties(dt2823_track_sim_pid PROPERTIES PASS_REGULAR_EXPRESSION "2000 of 2000 ticks.*RMS error")
  add_test(NAME dt2823_track_sim_ja COMMAND dt2823-track --fast --duration 0.25)
  set_tests_properties(dt2823_track_sim_ja PROPERTIES PASS_REGULAR_EXPRESSION "1000 of 1000 ticks.*D/A on exit: 0\\.000000 V")
  add_test(NAME dt2823_track_realtime COMMAND dt2823-track --plant linear --duration 0.1)
  set_tests_properties(dt2823_track_realtime PROPERTIES PASS_REGULAR_EXPRESSION "400 of 400 ticks.*wake-up latency p50")
  add_test(NAME dt2823_track_sigint
           COMMAND dt2823-track --plant linear --fast --raise-sigint-at 999 --out ${CMAKE_CURRENT_BINARY_DIR}/sigint.csv)
  set_tests_properties(dt2823_track_sigint PROPERTIES
                       PASS_REGULAR_EXPRESSION "stopped by signal after 1000 ticks.*D/A on exit: 0\\.000000 V.*1000 rows")
  # A refused option is named once, after the program's name (not "dt2823-track: dt2823-track: ...").
  add_test(NAME dt2823_track_bad_duration COMMAND dt2823-track --duration 0)
  set_tests_properties(dt2823_track_bad_duration PROPERTIES
                       PASS_REGULAR_EXPRESSION "^dt2823-track: duration = 0 must be > 0 s" FAIL_REGULAR_EXPRESSION "dt2823-track: dt2823-track")
  add_test(NAME dt2823_track_bad_base COMMAND dt2823-track --hardware 0x241)
  set_tests_properties(dt2823_track_bad_base PROPERTIES PASS_REGULAR_EXPRESSION "must be 16-byte aligned")
  # A base beyond 16 bits is refused as it is written, not truncated to port 0x0000 (the DMA controller).
  add_test(NAME dt2823_track_base_beyond_16_bits COMMAND dt2823-track --hardware 0x1000000000)
  set_tests_properties(dt2823_track_base_beyond_16_bits PROPERTIES
                       PASS_REGULAR_EXPRESSION "--hardware 0x1000000000: port base 0x1000000000 does not fit 16 bits")
  # Without --out no row is kept: 2*10^6 ticks run in 60 MB of address space (they needed 66 MB of rows alone).
  if(NOT MAGCTL_SANITIZE)
    add_test(NAME dt2823_track_no_rows_without_out
             COMMAND sh -c "ulimit -v 60000 && exec \"$0\" --plant linear --fast --duration 500" $<TARGET_FILE:dt2823-track>)
    set_tests_properties(dt2823_track_no_rows_without_out PROPERTIES
                         PASS_REGULAR_EXPRESSION "2000000 of 2000000 ticks.*RMS error 0\\.0[0-9]+ um.*D/A on exit: 0\\.000000 V")
  endif()
  add_test(NAME dt2823_track_base_system_board COMMAND dt2823-track --hardware 0x20)
  set_tests_properties(dt2823_track_base_system_board PROPERTIES PASS_REGULAR_EXPRESSION "system board's ports")
  if(dt2823_comedi)
    add_test(NAME dt2823_track_comedi COMMAND dt2823-track --comedi /dev/comedi-missing)
    set_tests_properties(dt2823_track_comedi PROPERTIES PASS_REGULAR_EXPRESSION "comedi_open\\(/dev/comedi-missing\\) failed")
  endif()
endif()
