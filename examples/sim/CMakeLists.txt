# magctl-sim: one closed-loop scenario from a JSON file (docs/scenarios.md).
if(NOT TARGET magctl::io)
  message(WARNING "magctl: nlohmann_json not found; magctl-sim is not built")
  return()
endif()

# The PI fit of "fit": true (Eigen's dynamic QR and SVD) is compiled once for the program and
# its tests.
add_library(magctl_sim_fit OBJECT fit_pi.cpp)
target_link_libraries(magctl_sim_fit PRIVATE magctl::io magctl_warnings)

add_executable(magctl-sim main.cpp)
target_link_libraries(magctl-sim PRIVATE magctl_sim_fit magctl::io magctl_warnings)
install(TARGETS magctl-sim RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} OPTIONAL)

if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main)
  # In-process tests: the parser's refusals, the runs against analytic values.
  add_executable(test_examples_sim scenario_test.cpp sim_app_test.cpp)
  target_link_libraries(test_examples_sim PRIVATE magctl_catch_main magctl_sim_fit magctl::io magctl_warnings)
  # support/counting_new.hpp (the no-heap check) and the shipped scenarios the tests start from.
  target_include_directories(test_examples_sim PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  target_compile_definitions(test_examples_sim PRIVATE MAGCTL_SIM_SCENARIOS="${CMAKE_CURRENT_SOURCE_DIR}/scenarios")
  add_test(NAME test_examples_sim COMMAND test_examples_sim)
  set_tests_properties(test_examples_sim PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})

  # Every shipped scenario runs, as a user runs it, and prints its table.
  file(GLOB sim_scenarios ${CMAKE_CURRENT_SOURCE_DIR}/scenarios/*.json)
  foreach(scenario IN LISTS sim_scenarios)
    get_filename_component(name ${scenario} NAME_WE)
    add_test(NAME sim_scenario_${name} COMMAND magctl-sim --scenario ${scenario})
    set_tests_properties(sim_scenario_${name} PROPERTIES TIMEOUT 10 PASS_REGULAR_EXPRESSION "RMS\\[um\\]")
  endforeach()

  # The warming runs (docs/adaptive.md, "The laws on the warming actuator"): 60 s each, so not
  # in scenarios/ (whose glob gives every file 10 s); one test runs them all and checks the
  # bounds stated in warming_test.cmake.
  add_test(NAME sim_warming
    COMMAND ${CMAKE_COMMAND} -DSIM=$<TARGET_FILE:magctl-sim> -DSRC=${CMAKE_CURRENT_SOURCE_DIR}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/warming_test.cmake)
  set_tests_properties(sim_warming PROPERTIES TIMEOUT 300)

  # The program's exit statuses and files: a refused file (2, named key), an unwritable trace
  # (2, nothing written), a trace with the header and duration * fs rows.
  add_test(NAME sim_cli
    COMMAND ${CMAKE_COMMAND} -DSIM=$<TARGET_FILE:magctl-sim> -DSRC=${CMAKE_CURRENT_SOURCE_DIR}
            -DWORK=${CMAKE_CURRENT_BINARY_DIR}/sim_cli_work -P ${CMAKE_CURRENT_SOURCE_DIR}/sim_cli_test.cmake)
endif()
