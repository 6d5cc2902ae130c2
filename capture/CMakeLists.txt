# vlight_capture: capture planning, the synthetic capture (Embree) and its embedded scenes.

# The embedded scenes (samples/sample_scene.json, samples/dome_scene.json) are compiled in as raw
# string literals. file(READ) runs at configure time, so the JSON is a configure dependency:
# editing it re-runs CMake, which regenerates the header (file(CONFIGURE) rewrites it only when
# its content changes).
function(vlight_embed_scene name symbol)
  set(json_file ${PROJECT_SOURCE_DIR}/samples/${name}_scene.json)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${json_file})
  file(READ ${json_file} VLIGHT_SCENE_JSON)
  file(CONFIGURE
    OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/generated/${name}_scene_json.h
    CONTENT "// Generated from samples/${name}_scene.json by capture/CMakeLists.txt. Do not edit.
#pragma once
namespace vlight::capture::detail {
inline constexpr const char* ${symbol} = R\"vlight_json(@VLIGHT_SCENE_JSON@)vlight_json\";
}  // namespace vlight::capture::detail
"
    @ONLY)
endfunction()
vlight_embed_scene(sample kSampleSceneJson)
vlight_embed_scene(dome kDomeSceneJson)

vlight_add_library(capture
  SOURCES
    src/calibrate.cpp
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
    opencv_core opencv_imgproc)
target_include_directories(vlight_capture PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
