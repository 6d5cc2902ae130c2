# vlight_interop: other tools' formats and protocols (RTI .lp so far; .ptm / .rti, multi-layer
# EXR and the OpenCV bridge come with issue 3).
vlight_add_library(interop
  SOURCES
    src/layers_exr.cpp
    src/lp.cpp
  PUBLIC_LIBS
    vlight::lightfield
    glm::glm
  PRIVATE_LIBS
    OpenImageIO::OpenImageIO)
# The OpenCV bridge is header-only; whoever includes it links OpenCV.
target_include_directories(vlight_interop PUBLIC ${OpenCV_INCLUDE_DIRS})
