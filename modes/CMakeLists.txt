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
    ${OpenCV_LIBS}
    TBB::tbb)
