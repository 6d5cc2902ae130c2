# vlight_capture: capture planning, the synthetic capture (Embree) and its sample scene.

# The sample scene is compiled in as a raw string literal. file(READ) runs at configure time, so
# the JSON is a configure dependency: editing it re-runs CMake, which regenerates the header
# (file(CONFIGURE) rewrites it only when its content changes).
set(VLIGHT_SAMPLE_SCENE_JSON_FILE ${PROJECT_SOURCE_DIR}/samples/sample_scene.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${VLIGHT_SAMPLE_SCENE_JSON_FILE})
file(READ ${VLIGHT_SAMPLE_SCENE_JSON_FILE} VLIGHT_SAMPLE_SCENE_JSON)
file(CONFIGURE
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/sample_scene_json.h
  CONTENT "// Generated from samples/sample_scene.json by capture/CMakeLists.txt. Do not edit.
#pragma once
namespace vlight::capture::detail {
inline constexpr const char* kSampleSceneJson = R\"vlight_json(@VLIGHT_SAMPLE_SCENE_JSON@)vlight_json\";
}  // namespace vlight::capture::detail
"
  @ONLY)

vlight_add_library(capture
  SOURCES
    src/ingest.cpp
    src/plan.cpp
    src/scene.cpp
    src/synth.cpp
  PUBLIC_LIBS
    vlight::lightfield
    vlight::interop
    glm::glm
  PRIVATE_LIBS
    embree
    TBB::tbb
    nlohmann_json::nlohmann_json
    tinyobjloader::tinyobjloader
    ${OpenCV_LIBS}
    OpenImageIO::OpenImageIO)
target_include_directories(vlight_capture PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
