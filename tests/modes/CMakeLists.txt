vlight_add_test(modes_tests
  SOURCES modes_test.cpp
  LIBS vlight::modes
  LABELS unit)
