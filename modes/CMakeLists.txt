# vlight_modes: the geometry-based shadow modes (RV rigid, RV non-rigid, VR projector), each a
# producer of the compositor's layers.
vlight_add_library(modes
  SOURCES
    src/frame_source.cpp
    src/modes.cpp
    src/producers.cpp
    src/runner.cpp
  PUBLIC_LIBS
    vlight::lightfield
    vlight::capture
  PRIVATE_LIBS
    nlohmann_json::nlohmann_json
    TBB::tbb)
# Video files and camera devices (video_io.h): OpenCV's videoio in a module loaded on first use.
add_library(vlight-video MODULE video/video_module.cpp)
target_include_directories(vlight-video PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(vlight-video PRIVATE opencv_core opencv_imgproc opencv_videoio)
set_target_properties(vlight-video PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${VLIGHT_MODULE_OUTPUT_DIR}
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
vlight_apply_common(vlight-video)
add_dependencies(vlight_modes vlight-video)
