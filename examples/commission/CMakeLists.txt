# magctl-commission and magctl-track: commissioning and tracking on any rig (docs/commissioning.md).
if(NOT TARGET magctl::io)
  message(WARNING "magctl: nlohmann_json not found; magctl-commission and magctl-track are not built")
  return()
endif()

foreach(tool IN ITEMS commission track)
  add_executable(magctl-${tool} ${tool}.cpp)
  target_link_libraries(magctl-${tool} PRIVATE magctl_sim_fit magctl::io magctl_warnings)
  install(TARGETS magctl-${tool} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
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
endif()
