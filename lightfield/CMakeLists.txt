# lightfield: the core of vlight (no GL, no window), as five targets whose dependencies point
# one way (DESIGN.md "Layout"):
#   core        data model, images and their files, pose paths, progress      (OpenEXR, libpng)
#   foreign     the OpenImageIO module (other image formats), loaded by core on first use
#   color       input conversion and the display transform, display output  <- core  (OCIO)
#   database    the package and the light grid                               <- core  (FLANN)
#   compositor  Eq. 1, Eq. 2, the spot model, the blend kernels              <- core
#   methods     the method registry, its producers, fitted models, relighter <- database, compositor
# vlight::lightfield is all of them, for consumers that want the whole core.
add_subdirectory(foreign)
add_subdirectory(core)
add_subdirectory(color)
add_subdirectory(database)
add_subdirectory(compositor)
add_subdirectory(methods)

add_library(vlight_lightfield INTERFACE)
add_library(vlight::lightfield ALIAS vlight_lightfield)
target_link_libraries(vlight_lightfield INTERFACE
  vlight::lightfield_core vlight::lightfield_color vlight::lightfield_database
  vlight::lightfield_compositor vlight::lightfield_methods)
