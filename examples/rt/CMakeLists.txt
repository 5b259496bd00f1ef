# The measured periodic real-time loop (docs/realtime.md): Linux only (clock_nanosleep,
# SCHED_FIFO, mlockall, pthread affinity).
if(NOT CMAKE_SYSTEM_NAME STREQUAL "Linux")
  message(STATUS "magctl: examples/rt needs Linux; magctl-rt-latency is not built")
  return()
endif()
find_package(Threads REQUIRED)

add_executable(magctl-rt-latency rt_latency.cpp)
target_link_libraries(magctl-rt-latency PRIVATE magctl::magctl magctl_warnings Threads::Threads)

if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main)
  add_executable(test_examples_rt periodic_loop_test.cpp latency_stats_test.cpp)
  target_link_libraries(test_examples_rt PRIVATE magctl_catch_main magctl::magctl magctl_warnings Threads::Threads)
  # support/ident_allocations.hpp: the counting malloc of the no-heap test.
  target_include_directories(test_examples_rt PRIVATE ${PROJECT_SOURCE_DIR}/tests)
  add_test(NAME test_examples_rt COMMAND test_examples_rt)
  # The program as the benchmark script runs it, and a bad command line.
  add_test(NAME rt_latency_runs COMMAND magctl-rt-latency --ticks 400 --load-us 5 --json)
  set_tests_properties(rt_latency_runs PROPERTIES PASS_REGULAR_EXPRESSION "\"deadlines\": 400,")
  add_test(NAME rt_latency_bad_rate COMMAND magctl-rt-latency --rate -5 --ticks 10)
  set_tests_properties(rt_latency_bad_rate PROPERTIES WILL_FAIL TRUE)
  add_test(NAME rt_latency_bad_option COMMAND magctl-rt-latency --rate fast)
  set_tests_properties(rt_latency_bad_option PROPERTIES WILL_FAIL TRUE)
  # A duration beyond the deadline count, and --duration with --ticks: usage errors naming the option.
  add_test(NAME rt_latency_cli
    COMMAND ${CMAKE_COMMAND} -DRT_LATENCY=$<TARGET_FILE:magctl-rt-latency> -P ${CMAKE_CURRENT_SOURCE_DIR}/rt_latency_cli_test.cmake)
endif()
