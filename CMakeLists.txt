cmake_minimum_required(VERSION 3.25)
project(magctl VERSION 0.1.0 DESCRIPTION "Identification and control of hysteretic smart actuators" LANGUAGES CXX)

# Top-level build or add_subdirectory: only the top level builds tests and tools by default.
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(magctl_is_top ON)
else()
  set(magctl_is_top OFF)
endif()
option(MAGCTL_BUILD_TESTS "Build the test suite" ${magctl_is_top})
option(MAGCTL_BUILD_EXAMPLES "Build the examples and tools" ${magctl_is_top})
option(MAGCTL_BUILD_BENCHMARKS "Build the Google Benchmark programs (the bench preset turns it on)" OFF)
option(MAGCTL_WERROR "Treat warnings in magctl's own targets as errors" OFF)
option(MAGCTL_SANITIZE "Build tests and tools with AddressSanitizer and UBSan" OFF)
option(MAGCTL_FUZZ "Build libFuzzer targets (needs clang)" OFF)
option(MAGCTL_BUILD_CHECKS "Build-system checks: every header alone, compile-fail tests, install-and-consume" ${magctl_is_top})

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

add_library(magctl INTERFACE)
add_library(magctl::magctl ALIAS magctl)
target_compile_features(magctl INTERFACE cxx_std_20)
target_include_directories(magctl INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(magctl INTERFACE Eigen3::Eigen)

# Opt-in headers that need NLopt (prediction-error identification, tuning). MAGCTL_HAS_NLOPT
# tells those headers that the target that links NLopt is in use.
set(magctl_install_targets magctl)
find_package(NLopt CONFIG QUIET)
if(NLopt_FOUND)
  add_library(magctl_nlopt INTERFACE)
  add_library(magctl::nlopt ALIAS magctl_nlopt)
  set_target_properties(magctl_nlopt PROPERTIES EXPORT_NAME nlopt)
  target_link_libraries(magctl_nlopt INTERFACE magctl NLopt::nlopt)
  target_compile_definitions(magctl_nlopt INTERFACE MAGCTL_HAS_NLOPT=1)
  list(APPEND magctl_install_targets magctl_nlopt)
  set(magctl_with_nlopt ON)
else()
  message(STATUS "magctl: NLopt not found, magctl::nlopt is not available")
  set(magctl_with_nlopt OFF)
endif()

# Opt-in offline I/O (include/magctl/io/: the streaming CSV reader, models as JSON).
find_package(nlohmann_json 3 CONFIG QUIET)
if(nlohmann_json_FOUND)
  add_library(magctl_io INTERFACE)
  add_library(magctl::io ALIAS magctl_io)
  set_target_properties(magctl_io PROPERTIES EXPORT_NAME io)
  target_link_libraries(magctl_io INTERFACE magctl nlohmann_json::nlohmann_json)
  list(APPEND magctl_install_targets magctl_io)
  set(magctl_with_io ON)
else()
  message(STATUS "magctl: nlohmann_json not found, magctl::io is not available")
  set(magctl_with_io OFF)
endif()

# Warnings for magctl's own targets (tests, tools, benchmarks), never forced on consumers.
add_library(magctl_warnings INTERFACE)
target_compile_options(magctl_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${MAGCTL_WERROR}>:-Werror>)
if(MAGCTL_SANITIZE)
  target_compile_options(magctl_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  target_link_options(magctl_warnings INTERFACE -fsanitize=address,undefined)
endif()

install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS ${magctl_install_targets} EXPORT magctlTargets)
set(magctl_cmake_dir ${CMAKE_INSTALL_DATADIR}/cmake/magctl)
install(EXPORT magctlTargets NAMESPACE magctl:: DESTINATION ${magctl_cmake_dir})
configure_package_config_file(cmake/magctlConfig.cmake.in ${PROJECT_BINARY_DIR}/magctlConfig.cmake
  INSTALL_DESTINATION ${magctl_cmake_dir})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/magctlConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/magctlConfig.cmake ${PROJECT_BINARY_DIR}/magctlConfigVersion.cmake
  DESTINATION ${magctl_cmake_dir})

if(MAGCTL_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
  # The io headers and their tests need nlohmann_json's target (tests/ links the core ones).
  if(TARGET magctl::io)
    foreach(t IN ITEMS magctl_header_check test_io_csv test_io_csv_memory test_io_model_json)
      if(TARGET ${t})
        target_link_libraries(${t} PRIVATE magctl::io)
      endif()
    endforeach()
  endif()
endif()
if(MAGCTL_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(MAGCTL_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
if(MAGCTL_FUZZ AND EXISTS ${PROJECT_SOURCE_DIR}/fuzz/CMakeLists.txt)
  add_subdirectory(fuzz)
endif()
