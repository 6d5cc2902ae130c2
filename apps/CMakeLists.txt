add_executable(vlight
  main.cpp
  cli_common.cpp
  cmd_capture.cpp
  cmd_eval.cpp
  cmd_interop.cpp
  cmd_modes.cpp
  cmd_package.cpp
  cmd_render.cpp)
target_link_libraries(vlight PRIVATE
  vlight::lightfield vlight::capture vlight::interop vlight::eval vlight::modes CLI11::CLI11 nlohmann_json::nlohmann_json TBB::tbb)
if(VLIGHT_BUILD_VIEWER)
  target_sources(vlight PRIVATE cmd_view.cpp)
  target_link_libraries(vlight PRIVATE vlight::viewer_window)
  target_compile_definitions(vlight PRIVATE VLIGHT_HAVE_VIEWER)
endif()
vlight_apply_common(vlight)
set_target_properties(vlight PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
