# The method registry: one file per method in src/, listed once in src/methods.def.
vlight_add_library(lightfield_methods
  SOURCES
    src/delaunay.cpp
    src/fitted.cpp
    src/depth_shadows.cpp
    src/flow.cpp
    src/frame_driver.cpp
    src/frame_producer.cpp
    src/hsh.cpp
    src/kernel.cpp
    src/light_flow.cpp
    src/light_space.cpp
    src/knn.cpp
    src/nearest.cpp
    src/nearfield.cpp
    src/nearfield_selector.cpp
    src/neural.cpp
    src/neural_model.cpp
    src/ptm.cpp
    src/rbf.cpp
    src/reflectance_model.cpp
    src/registry.cpp
    src/relighter.cpp
    src/shepard.cpp
  PUBLIC_LIBS
    vlight::lightfield_database
    vlight::lightfield_compositor
  PRIVATE_LIBS
    nlohmann_json::nlohmann_json
    opencv_core opencv_imgproc opencv_video
    TBB::tbb)

# The neural decoder's ELU (a compare-and-select per value) vectorises only when GCC may assume
# that floating-point compares do not trap; nothing in that file reads FP exception flags.
set_source_files_properties(src/neural_model.cpp PROPERTIES COMPILE_OPTIONS -fno-trapping-math)
