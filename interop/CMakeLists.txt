# vlight_interop: other tools' formats: RTI .lp light files, .ptm / .rti model files, the
# multi-layer EXR of the compositor's layers, and the header-only OpenCV bridge.
vlight_add_library(interop
  SOURCES
    src/layers_exr.cpp
    src/lp.cpp
    src/rti_formats.cpp
  PUBLIC_LIBS
    vlight::lightfield
    glm::glm)
# The OpenCV bridge is header-only; whoever includes it links OpenCV.
target_include_directories(vlight_interop PUBLIC ${OpenCV_INCLUDE_DIRS})
