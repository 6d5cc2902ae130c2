vlight_add_test(viewer_tests
  SOURCES controller_test.cpp osc_test.cpp
  LIBS vlight::viewer PkgConfig::LIBLO
  LABELS unit)
