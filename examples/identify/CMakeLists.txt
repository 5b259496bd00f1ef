# The identification walkthrough (README demo until the simulation demo exists) and the
# magctl-identify tool. Both need the prediction-error estimator, hence magctl::nlopt.
if(NOT TARGET magctl::nlopt)
  message(WARNING "magctl: NLopt not found; magctl-walkthrough and magctl-identify are not built")
  return()
endif()
if(NOT TARGET magctl::io)
  message(WARNING "magctl: nlohmann_json not found; magctl-walkthrough and magctl-identify are not built")
  return()
endif()

add_executable(magctl-walkthrough walkthrough.cpp)
target_link_libraries(magctl-walkthrough PRIVATE magctl::nlopt magctl_warnings)

add_executable(magctl-identify identify.cpp)
target_link_libraries(magctl-identify PRIVATE magctl::nlopt magctl::io magctl_warnings)
# `cmake --install` puts the tools that were built in <prefix>/bin (each tool: one install(TARGETS ...
# RUNTIME ... OPTIONAL): a tool not built is skipped, so building one tool, or none, installs).
install(TARGETS magctl-identify RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} OPTIONAL)

if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main)
  # In-process tests of run_identify.
  add_executable(test_examples_identify_app identify_app_test.cpp)
  target_link_libraries(test_examples_identify_app PRIVATE magctl_catch_main magctl::nlopt magctl::io magctl_warnings)
  add_test(NAME test_examples_identify_app COMMAND test_examples_identify_app)
  # The installed program as a user runs it: exit statuses, messages, the JSON keys.
  add_test(NAME identify_cli
    COMMAND ${CMAKE_COMMAND} -DIDENTIFY=$<TARGET_FILE:magctl-identify>
            -DWORK=${CMAKE_CURRENT_BINARY_DIR}/identify_cli_work -P ${CMAKE_CURRENT_SOURCE_DIR}/identify_cli_test.cmake)
  # The walkthrough runs to the end (it is the README demo) and writes its CSV files.
  add_test(NAME walkthrough_runs
    COMMAND magctl-walkthrough ${CMAKE_CURRENT_BINARY_DIR}/walkthrough_test_out)
  # A PEM or FIR row of the table that was refused, or a singular fit that was accepted, fails it.
  set_tests_properties(walkthrough_runs PROPERTIES TIMEOUT 120 FAIL_REGULAR_EXPRESSION "refused: ;unexpected")
endif()
