# The rig backend exec:COMMAND (exec_rig.hpp, docs/rig-protocol.md), the two rigs its tests
# drive, and the tests.
if(NOT TARGET magctl::io)
  message(WARNING "magctl: nlohmann_json not found; the exec rig and its tests are not built")
  return()
endif()

# Test rigs: standalone programs speaking magctl-rig/1 (no magctl code in them).
add_executable(magctl-rig-bouc-wen rigs/bouc_wen_rig.cpp)
add_executable(magctl-rig-misbehaving rigs/misbehaving_rig.cpp)
foreach(rig IN ITEMS magctl-rig-bouc-wen magctl-rig-misbehaving)
  target_compile_features(${rig} PRIVATE cxx_std_20)
  target_link_libraries(${rig} PRIVATE magctl_warnings)
endforeach()

if(MAGCTL_BUILD_TESTS AND TARGET magctl_catch_main)
  add_executable(test_examples_rig exec_rig_test.cpp)
  target_link_libraries(test_examples_rig PRIVATE magctl_catch_main magctl::io magctl_warnings)
  target_compile_definitions(test_examples_rig PRIVATE
    MAGCTL_RIG_BOUC_WEN="$<TARGET_FILE:magctl-rig-bouc-wen>"
    MAGCTL_RIG_MISBEHAVING="$<TARGET_FILE:magctl-rig-misbehaving>")
  add_dependencies(test_examples_rig magctl-rig-bouc-wen magctl-rig-misbehaving)
  add_test(NAME test_examples_rig COMMAND test_examples_rig)
  set_tests_properties(test_examples_rig PROPERTIES TIMEOUT 120)
endif()
