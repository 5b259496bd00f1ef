# From a recorded CSV to a running controller: the end-to-end example (docs/pipeline.md).
if(NOT TARGET magctl::nlopt OR NOT TARGET magctl::io)
  message(WARNING "magctl: magctl::nlopt or magctl::io missing; magctl-pipeline is not built")
  return()
endif()

add_executable(magctl-pipeline pipeline.cpp)
target_link_libraries(magctl-pipeline PRIVATE magctl::nlopt magctl::io magctl_warnings)

if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main)
  add_executable(test_examples_pipeline pipeline_test.cpp)
  target_link_libraries(test_examples_pipeline PRIVATE magctl_catch_main magctl::nlopt magctl::io magctl_warnings)
  add_test(NAME test_examples_pipeline COMMAND test_examples_pipeline)
  set_tests_properties(test_examples_pipeline PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  # The program as a user runs it, on both rigs, and on a model file it wrote.
  add_test(NAME pipeline_runs COMMAND magctl-pipeline --out ${CMAKE_CURRENT_BINARY_DIR}/pipeline_out)
  set_tests_properties(pipeline_runs PROPERTIES PASS_REGULAR_EXPRESSION "== thesis.*RMS error")
  add_test(NAME pipeline_loads_model
    COMMAND magctl-pipeline --model ${CMAKE_CURRENT_BINARY_DIR}/pipeline_out/bj-rig-model.json)
  set_tests_properties(pipeline_loads_model PROPERTIES DEPENDS pipeline_runs PASS_REGULAR_EXPRESSION "minimal realisation: 3 states")
endif()

if(MAGCTL_BUILD_TESTS AND TARGET magctl-identify)
  add_test(NAME pipeline_tool_route
    COMMAND ${CMAKE_COMMAND} -DIDENTIFY=$<TARGET_FILE:magctl-identify> -DPIPELINE=$<TARGET_FILE:magctl-pipeline>
            -DCSV=${CMAKE_CURRENT_BINARY_DIR}/pipeline_out/bj-rig-record.csv -DWORK=${CMAKE_CURRENT_BINARY_DIR}/tool_route
            -P ${CMAKE_CURRENT_SOURCE_DIR}/tool_route.cmake)
  set_tests_properties(pipeline_tool_route PROPERTIES DEPENDS pipeline_runs)
endif()
