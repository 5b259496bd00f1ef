# magctl-commission and magctl-track: commissioning and tracking on any rig (docs/commissioning.md).
if(NOT TARGET magctl::io)
  message(WARNING "magctl: nlohmann_json not found; magctl-commission and magctl-track are not built")
  return()
endif()

foreach(tool IN ITEMS commission track)
  add_executable(magctl-${tool} ${tool}.cpp)
  target_link_libraries(magctl-${tool} PRIVATE magctl_sim_fit magctl::io magctl_warnings)
  install(TARGETS magctl-${tool} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endforeach()
