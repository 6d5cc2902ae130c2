vlight_add_test(modes_tests
  SOURCES json_readers_test.cpp modes_test.cpp
  LIBS vlight::modes
  LABELS unit)
