# libFuzzer targets (clang only; the root CMakeLists adds this folder when MAGCTL_FUZZ=ON).
# scripts/fuzz.sh builds them with the `fuzz` preset and runs each for a bounded time with the
# seeds in fuzz/seeds/<name>/. Eigen's assertions stay on (-UNDEBUG): an assertion is a crash.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "MAGCTL_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
endif()
if(NOT TARGET magctl::io OR NOT TARGET magctl::nlopt)
  message(FATAL_ERROR "MAGCTL_FUZZ needs nlohmann_json (magctl::io) and NLopt (magctl::nlopt)")
endif()

set(magctl_fuzz_flags -fsanitize=fuzzer,address,undefined -fno-sanitize-recover=all
    -fno-omit-frame-pointer -UNDEBUG)

add_executable(csv-fuzz csv_fuzz.cpp)
target_link_libraries(csv-fuzz PRIVATE magctl::io magctl_warnings)

add_executable(identify-fuzz identify_fuzz.cpp)
target_link_libraries(identify-fuzz PRIVATE magctl::nlopt magctl::io magctl_warnings)

add_executable(model-json-fuzz model_json_fuzz.cpp)
target_link_libraries(model-json-fuzz PRIVATE magctl::io magctl_warnings)

add_executable(scenario-fuzz scenario_fuzz.cpp)
target_link_libraries(scenario-fuzz PRIVATE magctl::io magctl_warnings)

add_executable(controller-file-fuzz controller_file_fuzz.cpp)
target_link_libraries(controller-file-fuzz PRIVATE magctl::io magctl_warnings)

# make_reference builds the reference with magctl-sim's code, whose PI fit is compiled apart.
add_executable(commission-spec-fuzz commission_spec_fuzz.cpp ${PROJECT_SOURCE_DIR}/examples/sim/fit_pi.cpp)
target_link_libraries(commission-spec-fuzz PRIVATE magctl::io magctl_warnings)

add_executable(rig-protocol-fuzz rig_protocol_fuzz.cpp)
target_link_libraries(rig-protocol-fuzz PRIVATE magctl::io magctl_warnings)

foreach(t IN ITEMS csv-fuzz identify-fuzz model-json-fuzz scenario-fuzz controller-file-fuzz commission-spec-fuzz
                   rig-protocol-fuzz)
  target_compile_options(${t} PRIVATE ${magctl_fuzz_flags})
  target_link_options(${t} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
