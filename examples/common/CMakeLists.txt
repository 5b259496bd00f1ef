# What every tool shares: output_file.hpp, the rule by which outputs are written (docs/tools.md,
# "Output files"). Header-only; the tools include it as "../common/output_file.hpp".
if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main)
  add_executable(test_examples_common output_file_test.cpp)
  target_link_libraries(test_examples_common PRIVATE magctl_catch_main magctl_warnings)
  add_test(NAME test_examples_common COMMAND test_examples_common)
  set_tests_properties(test_examples_common PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR} TIMEOUT 60)
endif()
