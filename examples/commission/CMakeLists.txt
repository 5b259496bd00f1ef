# magctl-commission and magctl-track: commissioning and tracking on any rig (docs/commissioning.md).
if(NOT TARGET magctl::io)
  message(WARNING "magctl: nlohmann_json not found; magctl-commission and magctl-track are not built")
  return()
endif()

foreach(tool IN ITEMS commission track)
  add_executable(magctl-${tool} ${tool}.cpp)
  target_link_libraries(magctl-${tool} PRIVATE magctl_sim_fit magctl::io magctl_warnings)
  install(TARGETS magctl-${tool} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} OPTIONAL)
endforeach()

if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main)
  add_executable(test_examples_commission commission_test.cpp)
  target_link_libraries(test_examples_commission PRIVATE magctl_catch_main magctl_sim_fit magctl::io magctl_warnings)
  target_include_directories(test_examples_commission PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  add_test(NAME test_examples_commission COMMAND test_examples_commission)
endif()

# Not in the sanitizer build (as demo_runs: minutes of simulation at -O0 that test no other path).
if(MAGCTL_BUILD_TESTS AND NOT MAGCTL_SANITIZE)  # the rigs are examples/rig's targets (resolved at generation)
  add_test(NAME commission_rigs
    COMMAND ${CMAKE_COMMAND} -DCOMMISSION=$<TARGET_FILE:magctl-commission> -DTRACK=$<TARGET_FILE:magctl-track>
            -DBOUC_WEN=$<TARGET_FILE:magctl-rig-bouc-wen> -DMISBEHAVING=$<TARGET_FILE:magctl-rig-misbehaving>
            -DRIGS=${CMAKE_CURRENT_SOURCE_DIR}/rigs -DWORK=${CMAKE_CURRENT_BINARY_DIR}/commission_rigs_work
            -P ${CMAKE_CURRENT_SOURCE_DIR}/commission_cli_test.cmake)
  set_tests_properties(commission_rigs PROPERTIES TIMEOUT 900)
  add_test(NAME commission_adaptive
    COMMAND ${CMAKE_COMMAND} -DCOMMISSION=$<TARGET_FILE:magctl-commission> -DTRACK=$<TARGET_FILE:magctl-track>
            -DRIGS=${CMAKE_CURRENT_SOURCE_DIR}/rigs -DWORK=${CMAKE_CURRENT_BINARY_DIR}/commission_adaptive_work
            -P ${CMAKE_CURRENT_SOURCE_DIR}/adaptive_cli_test.cmake)
  set_tests_properties(commission_adaptive PROPERTIES TIMEOUT 600)
endif()

# The dt2823: and comedi: rigs (hardware_rigs.hpp) use the DT2823 adapter's target (its Comedi
# detection) where examples/dt2823 builds it (Linux); its test runs on the simulated board.
foreach(tool IN ITEMS commission track)
  target_link_libraries(magctl-${tool} PRIVATE $<TARGET_NAME_IF_EXISTS:magctl_dt2823>)
endforeach()
if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main AND CMAKE_SYSTEM_NAME STREQUAL "Linux")
  find_package(Threads REQUIRED)
  add_executable(test_commission_hardware_rigs hardware_rigs_test.cpp)
  target_link_libraries(test_commission_hardware_rigs PRIVATE magctl_catch_main magctl::magctl Threads::Threads magctl_warnings
                        $<TARGET_NAME_IF_EXISTS:magctl_dt2823>)
  target_include_directories(test_commission_hardware_rigs PRIVATE ${PROJECT_SOURCE_DIR}/tests ${PROJECT_SOURCE_DIR}/examples)
  add_test(NAME test_commission_hardware_rigs COMMAND test_commission_hardware_rigs)
  # The programs refuse the real board here (no port I/O, no Comedi device) naming why, exit 1.
  add_test(NAME commission_rig_dt2823_refused
           COMMAND ${CMAKE_COMMAND} -DCOMMISSION=$<TARGET_FILE:magctl-commission> -DWORK=${CMAKE_CURRENT_BINARY_DIR}/hardware_rigs_work
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/hardware_rigs_cli_test.cmake)
endif()
