vlight_add_test(lightfield_tests
  SOURCES
    blend_test.cpp
    compositor_test.cpp
    interpolants_test.cpp
    light_grid_test.cpp
    package_test.cpp
    pose_path_test.cpp
    relighter_test.cpp
    spot_test.cpp
  LIBS vlight::lightfield
  LABELS unit)
