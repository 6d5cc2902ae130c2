# vlight_viewer: the interactive flashlight viewer. So far its window-free parts: the input
# logic (mouse, keys -> pose and view settings) and the OSC tracker receiver.
vlight_add_library(viewer
  SOURCES
    src/controller.cpp
    src/osc.cpp
  PUBLIC_LIBS
    vlight::lightfield
    glm::glm
  PRIVATE_LIBS
    PkgConfig::LIBLO
    Threads::Threads)
