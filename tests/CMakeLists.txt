find_package(Catch2 2 REQUIRED)

add_library(magctl_catch_main OBJECT catch_main.cpp)
target_link_libraries(magctl_catch_main PUBLIC Catch2::Catch2)
# The same language level as the tests: Catch2 declares its string_view support by it (clang 14
# defaults to C++14, where the runner would lack StringMaker<std::string_view>).
target_compile_features(magctl_catch_main PUBLIC cxx_std_20)
# The runner is Catch2's own code, not under test: unoptimised, it compiles in a third of the time.
target_compile_options(magctl_catch_main PRIVATE -O0)

# What every test TU is compiled with (the precompiled header must see the same flags).
add_library(magctl_test_common INTERFACE)
target_link_libraries(magctl_test_common INTERFACE Catch2::Catch2 magctl::magctl magctl_warnings)
if(TARGET magctl::nlopt)
  target_link_libraries(magctl_test_common INTERFACE magctl::nlopt)
endif()
target_include_directories(magctl_test_common INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})

# One precompiled header for all test TUs: Catch2 and Eigen, third-party code only (a magctl
# header in it would be parsed before a test's own macros, and could hide a missing #include;
# the header self-checks below compile without it). Reused by every test target.
option(MAGCTL_TEST_PCH "Precompile Catch2 and Eigen for the test TUs" ON)
if(MAGCTL_TEST_PCH)
  file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/pch_anchor.cpp CONTENT "// anchors the tests' precompiled header\n")
  add_library(magctl_test_pch OBJECT ${CMAKE_CURRENT_BINARY_DIR}/pch_anchor.cpp)
  target_link_libraries(magctl_test_pch PRIVATE magctl_test_common)
  target_precompile_headers(magctl_test_pch PRIVATE
    <catch2/catch.hpp> <Eigen/Core>
    <algorithm> <array> <cmath> <complex> <cstdint> <limits> <numeric> <random> <span> <string>
    <string_view> <type_traits> <vector>)
endif()

# Test cases tagged [long] (10⁷-step endurance runs) run in the default build only: under
# ASan + UBSan at -O0 they take minutes (the RLS one 500 s) and test no other code path.
if(MAGCTL_SANITIZE)
  set(magctl_test_filter "~[long]")
else()
  set(magctl_test_filter "")
endif()

# One executable per test file: tests/<layer>/<name>_test.cpp → test_<layer>_<name>.
# (Linking one costs ≈ 0.3 s: merging files into fewer executables would save little.)
file(GLOB_RECURSE magctl_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(src IN LISTS magctl_test_sources)
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${src})
  get_filename_component(dir ${rel} DIRECTORY)
  get_filename_component(name ${rel} NAME_WE)
  string(REGEX REPLACE "_test$" "" name ${name})
  string(REPLACE "/" "_" dir "${dir}")
  set(target test_${dir}_${name})
  add_executable(${target} ${src})
  target_link_libraries(${target} PRIVATE magctl_catch_main magctl_test_common)
  # A file that configures Eigen, Catch2 or the standard library by a macro before its includes
  # (Eigen's EIGEN_RUNTIME_NO_MALLOC heap check, a counting eigen_assert) cannot take the
  # precompiled header, which would include them first.
  file(STRINGS ${src} configures REGEX "^[ \t]*#[ \t]*define[ \t]+(EIGEN_|eigen_|CATCH_|_GLIBCXX|NDEBUG)")
  if(MAGCTL_TEST_PCH AND NOT configures)
    target_precompile_headers(${target} REUSE_FROM magctl_test_pch)
  endif()
  add_test(NAME ${target} COMMAND ${target} ${magctl_test_filter})
endforeach()

# Build-system checks (off in the sanitizer build: they test compilation, not behaviour).
if(MAGCTL_BUILD_CHECKS)
  # Every public header compiles on its own (included twice: the include guard), with
  # -fno-exceptions -fno-rtti (the firmware flags; a header that compiles so compiles without
  # them too), without the precompiled header, at -O0 (nothing is instantiated but what a
  # header instantiates by itself).
  file(GLOB_RECURSE magctl_headers CONFIGURE_DEPENDS RELATIVE ${PROJECT_SOURCE_DIR}/include
    ${PROJECT_SOURCE_DIR}/include/magctl/*.hpp)
  set(header_tus "")
  foreach(h IN LISTS magctl_headers)
    string(MAKE_C_IDENTIFIER ${h} id)
    set(tu ${CMAKE_CURRENT_BINARY_DIR}/header_check/${id}.cpp)
    file(CONFIGURE OUTPUT ${tu} CONTENT "#include \"${h}\"\n#include \"${h}\"  // include guard\n")
    list(APPEND header_tus ${tu})
  endforeach()
  add_library(magctl_header_check OBJECT ${header_tus})
  target_link_libraries(magctl_header_check PRIVATE magctl::magctl magctl_warnings)
  if(TARGET magctl::nlopt)
    target_link_libraries(magctl_header_check PRIVATE magctl::nlopt)
  endif()
  target_compile_options(magctl_header_check PRIVATE -fno-exceptions -fno-rtti -O0)

  # Compile-fail tests: tests/compile_fail/<name>.cpp must compile without MAGCTL_COMPILE_FAIL
  # and must fail with it, with a diagnostic matching its "// expect-error: REGEX" line.
  file(GLOB magctl_cf_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/compile_fail/*.cpp)
  foreach(src IN LISTS magctl_cf_sources)
    get_filename_component(name ${src} NAME_WE)
    file(STRINGS ${src} expect REGEX "// expect-error: ")
    string(REGEX REPLACE ".*// expect-error: " "" expect "${expect}")
    add_library(cf_ok_${name} OBJECT ${src})
    add_library(cf_${name} OBJECT EXCLUDE_FROM_ALL ${src})
    target_compile_definitions(cf_${name} PRIVATE MAGCTL_COMPILE_FAIL)
    foreach(t IN ITEMS cf_ok_${name} cf_${name})  # the tests' flags, so they can take the PCH
      target_link_libraries(${t} PRIVATE magctl_test_common)
      if(MAGCTL_TEST_PCH)
        target_precompile_headers(${t} REUSE_FROM magctl_test_pch)
      endif()
    endforeach()
    add_test(NAME compile_fail_${name}
      COMMAND ${CMAKE_COMMAND} --build ${CMAKE_BINARY_DIR} --target cf_${name})
    set_tests_properties(compile_fail_${name} PROPERTIES PASS_REGULAR_EXPRESSION "${expect}")
  endforeach()

  # Documented programs compile and run: every ```cpp block of README.md and docs/*.md that
  # is a whole program (it has `int main(`) is extracted at configure time, built against the
  # targets a user would link, and run by ctest (docs_<page>_<n>). Fragments (no main) are
  # compiled by the tests that quote them (tests/control/docs_example_test.cpp).
  file(GLOB magctl_doc_pages CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/docs/*.md)
  foreach(page IN ITEMS ${PROJECT_SOURCE_DIR}/README.md ${magctl_doc_pages})
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${page})
    get_filename_component(page_name ${page} NAME_WE)
    string(MAKE_C_IDENTIFIER ${page_name} page_id)
    file(READ ${page} text)
    # A CMake list splits on ';' and does not split inside unbalanced '[' ']': hide them.
    string(REPLACE ";" "@SEMI@" text "${text}")
    string(REPLACE "[" "@LB@" text "${text}")
    string(REPLACE "]" "@RB@" text "${text}")
    string(REGEX MATCHALL "```cpp\n[^`]*```" blocks "${text}")
    set(n 0)
    foreach(block IN LISTS blocks)
      if(NOT block MATCHES "int main\\(")
        continue()
      endif()
      math(EXPR n "${n} + 1")
      string(REGEX REPLACE "^```cpp\n" "" code "${block}")
      string(REGEX REPLACE "```$" "" code "${code}")
      string(REPLACE "@SEMI@" ";" code "${code}")
      string(REPLACE "@LB@" "[" code "${code}")
      string(REPLACE "@RB@" "]" code "${code}")
      set(target docs_${page_id}_${n})
      set(opt_in OFF)
      set(nlopt_only OFF)
      if(code MATCHES "magctl/ident/pem.hpp|magctl/io/")
        if(NOT TARGET magctl::nlopt OR NOT TARGET magctl::io)
          continue()
        endif()
        set(opt_in ON)
      elseif(code MATCHES "magctl/tune|magctl/sim/pi_fit.hpp")
        if(NOT TARGET magctl::nlopt)
          continue()
        endif()
        set(nlopt_only ON)
      endif()
      file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/docs_programs/${target}.cpp CONTENT "${code}" @ONLY)
      add_executable(${target} ${CMAKE_CURRENT_BINARY_DIR}/docs_programs/${target}.cpp)
      target_link_libraries(${target} PRIVATE magctl::magctl magctl_warnings)
      if(opt_in)
        target_link_libraries(${target} PRIVATE magctl::nlopt magctl::io)
      elseif(nlopt_only)
        target_link_libraries(${target} PRIVATE magctl::nlopt)
      endif()
      # A program that ends with a "// Output:" comment block must print exactly those lines.
      set(expected "")
      if(code MATCHES "\n// Output:\n(.*)$")
        string(REGEX REPLACE "(^|\n)// ?" "\\1" expected "${CMAKE_MATCH_1}")
      endif()
      file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/docs_programs/${target}.expected CONTENT "${expected}" @ONLY)
      add_test(NAME ${target}
        COMMAND ${CMAKE_COMMAND} -DPROGRAM=$<TARGET_FILE:${target}>
                -DEXPECTED=${CMAKE_CURRENT_BINARY_DIR}/docs_programs/${target}.expected
                -P ${CMAKE_CURRENT_SOURCE_DIR}/docs_program.cmake
        WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/docs_programs)
    endforeach()
  endforeach()

  # Installing and consuming: find_package from an install prefix, and add_subdirectory.
  add_test(NAME install_and_consume
    COMMAND ${CMAKE_COMMAND} -DMAGCTL_SOURCE=${PROJECT_SOURCE_DIR} -DMAGCTL_BUILD=${PROJECT_BINARY_DIR}
            -DWORK=${CMAKE_CURRENT_BINARY_DIR}/consumer_work -DCXX=${CMAKE_CXX_COMPILER}
            -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_consumer.cmake)
  set_tests_properties(install_and_consume PROPERTIES TIMEOUT 600)
endif()

# ---- Result::value() on an error (core/result.hpp) --------------------------------------------
# Catch2 v2 has no death tests: a probe program accesses a failed Result and expect_abort.cmake
# checks that it aborts, with the error on stderr (hosted default) or nothing (the terse build).
add_executable(magctl_bad_result_access core/bad_result_access.cpp)
add_executable(magctl_bad_result_access_terse core/bad_result_access.cpp)
target_compile_definitions(magctl_bad_result_access_terse PRIVATE MAGCTL_TERSE_ERRORS)
foreach(probe IN ITEMS magctl_bad_result_access magctl_bad_result_access_terse)
  target_link_libraries(${probe} PRIVATE magctl::magctl magctl_warnings)
endforeach()
foreach(mode IN ITEMS value const_value rvalue deref arrow)
  add_test(NAME core_result_${mode}_on_error_prints_and_aborts
    COMMAND ${CMAKE_COMMAND} -DPROGRAM=$<TARGET_FILE:magctl_bad_result_access> -DARG=${mode} -DEXPECT_ABORT=ON
            "-DSTDERR_REGEX=^magctl: value\\(\\) of a failed Result: invalid argument: Gain: k = -1.5 must be >= 0\n$"
            -P ${CMAKE_CURRENT_SOURCE_DIR}/core/expect_abort.cmake)
endforeach()
add_test(NAME core_result_value_terse_aborts_silently
  COMMAND ${CMAKE_COMMAND} -DPROGRAM=$<TARGET_FILE:magctl_bad_result_access_terse> -DARG=value -DEXPECT_ABORT=ON
          -DSTDERR_REGEX= -P ${CMAKE_CURRENT_SOURCE_DIR}/core/expect_abort.cmake)
add_test(NAME core_result_value_on_success_exits_normally
  COMMAND ${CMAKE_COMMAND} -DPROGRAM=$<TARGET_FILE:magctl_bad_result_access> -DARG=ok -DEXPECT_ABORT=OFF
          -P ${CMAKE_CURRENT_SOURCE_DIR}/core/expect_abort.cmake)
