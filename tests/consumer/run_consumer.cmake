# Installs magctl from its build tree into a scratch prefix, then builds and runs the consumer
# project against it with find_package, and once more through add_subdirectory. When the build
# has NLopt and nlohmann_json, the consumer must also find magctl::nlopt and magctl::io, and
# the installed magctl-identify must run. First, a build whose tools were not built installs too.
file(REMOVE_RECURSE ${WORK})

# The headers-only route of docs/tools.md: a fresh configure with the tools on, nothing built,
# then `cmake --install`. A tool that was not built is skipped (install(TARGETS ... OPTIONAL));
# the headers and the package are installed and the install exits 0.
execute_process(COMMAND ${CMAKE_COMMAND} -S ${MAGCTL_SOURCE} -B ${WORK}/unbuilt -DCMAKE_CXX_COMPILER=${CXX}
    -DMAGCTL_BUILD_EXAMPLES=ON -DMAGCTL_BUILD_TESTS=OFF -DMAGCTL_BUILD_CHECKS=OFF
  RESULT_VARIABLE rc OUTPUT_QUIET)
if(rc)
  message(FATAL_ERROR "unbuilt: configure failed (${rc})")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --install ${WORK}/unbuilt --prefix ${WORK}/unbuilt-prefix
  RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc)
  message(FATAL_ERROR "installing a build whose tools were not built failed (${rc}):\n${err}")
endif()
foreach(file IN ITEMS include/magctl/magctl.hpp include/magctl/io/csv.hpp share/cmake/magctl/magctlConfig.cmake
                      share/cmake/magctl/magctlConfigVersion.cmake share/cmake/magctl/magctlTargets.cmake)
  if(NOT EXISTS ${WORK}/unbuilt-prefix/${file})
    message(FATAL_ERROR "installing without the tools built: ${file} missing")
  endif()
endforeach()
file(GLOB tools ${WORK}/unbuilt-prefix/bin/*)
if(tools)
  message(FATAL_ERROR "installing without the tools built installed ${tools}")
endif()
message(STATUS "unbuilt: headers and package installed, no tool")
execute_process(COMMAND ${CMAKE_COMMAND} --install ${MAGCTL_BUILD} --prefix ${WORK}/prefix
  RESULT_VARIABLE rc)
if(rc)
  message(FATAL_ERROR "install failed (${rc})")
endif()

file(STRINGS ${MAGCTL_BUILD}/CMakeCache.txt nlopt_dir REGEX "^NLopt_DIR:")
file(STRINGS ${MAGCTL_BUILD}/CMakeCache.txt json_dir REGEX "^nlohmann_json_DIR:")
file(STRINGS ${MAGCTL_BUILD}/CMakeCache.txt examples REGEX "^MAGCTL_BUILD_EXAMPLES:BOOL=ON")
set(optional OFF)
if(nlopt_dir AND json_dir AND NOT nlopt_dir MATCHES "NOTFOUND" AND NOT json_dir MATCHES "NOTFOUND")
  set(optional ON)
endif()

if(optional AND examples)
  execute_process(COMMAND ${WORK}/prefix/bin/magctl-identify --help RESULT_VARIABLE rc OUTPUT_VARIABLE help)
  if(rc OR NOT help MATCHES "usage: magctl-identify")
    message(FATAL_ERROR "the installed magctl-identify --help failed (${rc})")
  endif()
  message(STATUS "installed magctl-identify runs")
endif()

foreach(mode IN ITEMS package subdir)
  if(mode STREQUAL package)
    set(args -DCMAKE_PREFIX_PATH=${WORK}/prefix)
  else()
    set(args -DMAGCTL_SUBDIR=${MAGCTL_SOURCE})
  endif()
  execute_process(COMMAND ${CMAKE_COMMAND} -S ${CMAKE_CURRENT_LIST_DIR} -B ${WORK}/${mode}
      -DCMAKE_CXX_COMPILER=${CXX} -DMAGCTL_EXPECT_OPTIONAL=${optional} ${args} RESULT_VARIABLE rc)
  if(rc)
    message(FATAL_ERROR "${mode}: configure failed (${rc})")
  endif()
  set(programs consumer)
  if(optional)
    list(APPEND programs consumer_io)
  endif()
  foreach(program IN LISTS programs)
    execute_process(COMMAND ${CMAKE_COMMAND} --build ${WORK}/${mode} --target ${program} RESULT_VARIABLE rc)
    if(rc)
      message(FATAL_ERROR "${mode}: building ${program} failed (${rc})")
    endif()
    execute_process(COMMAND ${WORK}/${mode}/${program} RESULT_VARIABLE rc)
    if(rc)
      message(FATAL_ERROR "${mode}: ${program} returned ${rc}")
    endif()
    message(STATUS "${mode}: ${program} OK")
  endforeach()
endforeach()
