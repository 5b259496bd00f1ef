# The demo (README's first command): the thesis's experiment in simulation (docs/results.md).
if(NOT TARGET magctl::nlopt)
  message(WARNING "magctl: magctl::nlopt missing; magctl-demo is not built")
  return()
endif()

add_executable(magctl-demo demo.cpp)
target_link_libraries(magctl-demo PRIVATE magctl::nlopt magctl_warnings)

if(MAGCTL_BUILD_TESTS)
  add_test(NAME demo_runs COMMAND magctl-demo --quick --no-plot --out ${CMAKE_CURRENT_BINARY_DIR}/demo_out)
  set_tests_properties(demo_runs PROPERTIES PASS_REGULAR_EXPRESSION "tuned SMC \\+ inverse PI")
endif()
