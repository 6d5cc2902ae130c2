vlight_add_library(lightfield_core
  SOURCES
    src/camera.cpp
    src/file_io.cpp
    src/image.cpp
    src/jpeg_check.cpp
    src/json_reader.cpp
    src/pose_path.cpp
    src/progress.cpp
  PUBLIC_LIBS
    glm::glm
    nlohmann_json::nlohmann_json  # detail/json_reader.h only; header-only
  PRIVATE_LIBS
    OpenImageIO::OpenImageIO
    Imath::Imath
    JPEG::JPEG)
