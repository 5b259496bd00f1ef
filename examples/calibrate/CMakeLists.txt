# magctl-calibrate: NLopt calibration of the Terfenol-D preset (sim/presets/terfenol.hpp).
if(NOT TARGET magctl::nlopt)
  message(WARNING "magctl: NLopt not found; magctl-calibrate is not built")
  return()
endif()

add_executable(magctl-calibrate calibrate.cpp)
target_link_libraries(magctl-calibrate PRIVATE magctl::nlopt magctl_warnings)

if(MAGCTL_BUILD_TESTS)
  # The committed preset, measured by the tool (the preset test measures it independently).
  add_test(NAME calibrate_check COMMAND magctl-calibrate --check)
  set_tests_properties(calibrate_check PROPERTIES TIMEOUT 60)
endif()
