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

# The neural trainer (libtorch), a program of its own so that vlight never loads libtorch.
option(VLIGHT_BUILD_NEURAL_TRAINER "Build vlight-neural-train when libtorch is found" ON)
if(VLIGHT_BUILD_NEURAL_TRAINER AND NOT VLIGHT_SANITIZE AND NOT VLIGHT_BUILD_FUZZ)
  find_package(Torch QUIET)
  if(Torch_FOUND)
    add_subdirectory(neural_train)
  else()
    message(STATUS "libtorch not found: vlight-neural-train is not built (apt install libtorch-dev)")
  endif()
endif()
