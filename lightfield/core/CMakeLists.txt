vlight_add_library(lightfield_core
  SOURCES
    src/camera.cpp
    src/file_io.cpp
    src/exr_file.cpp
    src/foreign_images.cpp
    src/image.cpp
    src/modules.cpp
    src/json_reader.cpp
    src/pose_path.cpp
    src/progress.cpp
  PUBLIC_LIBS
    glm::glm
    nlohmann_json::nlohmann_json  # detail/json_reader.h only; header-only
  PRIVATE_LIBS
    OpenEXR::OpenEXR
    Imath::Imath
    PNG::PNG
    PkgConfig::DEFLATE
    ${CMAKE_DL_LIBS})
# Where image.h's foreign path finds the OpenImageIO module in the build tree (tests, benches;
# an installed or relocated vlight looks beside its program, ../lib/vlight).
target_compile_definitions(vlight_lightfield_core PRIVATE
  VLIGHT_MODULE_BUILD_DIR="${VLIGHT_MODULE_OUTPUT_DIR}")
# Whatever reads images needs the module built.
add_dependencies(vlight_lightfield_core vlight-oiio)
