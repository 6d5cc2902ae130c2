vlight_add_test(lightfield_tests
  SOURCES
    blend_test.cpp
    flow_test.cpp
    compositor_test.cpp
    depth_shadows_test.cpp
    exr_file_test.cpp
    frame_driver_test.cpp
    interpolants_test.cpp
    light_grid_test.cpp
    light_space_test.cpp
    neural_model_test.cpp
    nearfield_test.cpp
    package_test.cpp
    pose_path_test.cpp
    progress_test.cpp
    reflectance_model_test.cpp
    relighter_test.cpp
    spot_test.cpp
  LIBS vlight::lightfield OpenImageIO::OpenImageIO TBB::tbb
  LABELS unit)
# The same kernel tests on the portable (non-AVX2) code paths.
add_test(NAME lightfield_portable_kernels
  COMMAND lightfield_tests --gtest_filter=Blend*:ExrFile*:FrameDriver*:Spot*:Relighter*:Half*:ReflectanceModel*:Nearfield*:LightSpace*:NeuralModel*:DisplayTransform.Rgba8*)
set_tests_properties(lightfield_portable_kernels PROPERTIES
  ENVIRONMENT VLIGHT_PORTABLE_KERNELS=1 LABELS unit TIMEOUT 300)
