# A downstream project: uses magctl either installed (find_package) or vendored (add_subdirectory).
cmake_minimum_required(VERSION 3.25)
project(magctl_consumer LANGUAGES CXX)
if(MAGCTL_SUBDIR)
  add_subdirectory(${MAGCTL_SUBDIR} magctl)
else()
  find_package(magctl 0.1 CONFIG REQUIRED)
endif()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE magctl::magctl)

# The opt-in targets: a model file read with magctl::io, a prediction-error fit with magctl::nlopt.
if(TARGET magctl::io AND TARGET magctl::nlopt)
  add_executable(consumer_io io_main.cpp)
  target_link_libraries(consumer_io PRIVATE magctl::io magctl::nlopt)
elseif(MAGCTL_EXPECT_OPTIONAL)
  message(FATAL_ERROR "magctl was built with NLopt and nlohmann_json, but magctl::nlopt or magctl::io is missing")
endif()
