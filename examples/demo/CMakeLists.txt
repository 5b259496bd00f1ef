# The demo (README's first command): the thesis's experiment in simulation (docs/results.md).
if(NOT TARGET magctl::nlopt)
  message(WARNING "magctl: magctl::nlopt missing; magctl-demo is not built")
  return()
endif()

add_executable(magctl-demo demo.cpp)
target_link_libraries(magctl-demo PRIVATE magctl::nlopt magctl_warnings)
# The commissioning section (commissioned.cpp: the procedure of examples/commission on the
# simulated rig), with magctl-sim's plant builder and the io layer.
if(TARGET magctl::io)  # magctl_sim_fit: examples/sim's object library (resolved at generation)
  target_sources(magctl-demo PRIVATE commissioned.cpp)
  target_link_libraries(magctl-demo PRIVATE magctl_sim_fit magctl::io)
  target_compile_definitions(magctl-demo PRIVATE MAGCTL_DEMO_COMMISSIONING=1)
endif()

# Not under the sanitizers: at -O0 with ASan the quick demo takes minutes, and every part it runs
# has its own tests there.
if(MAGCTL_BUILD_TESTS AND NOT MAGCTL_SANITIZE)
  add_test(NAME demo_runs COMMAND magctl-demo --quick --no-plot --out ${CMAKE_CURRENT_BINARY_DIR}/demo_out)
  # The memory's analysis: a periodic error is learned, so every row with a memory (the table runs
  # it only where the small-gain check found a kr) ends below the same controller without it.
  set_tests_properties(demo_runs PROPERTIES PASS_REGULAR_EXPRESSION "every memory row learned: [1-9]"
                                            FAIL_REGULAR_EXPRESSION "NOT below its feedback-only row")
endif()
