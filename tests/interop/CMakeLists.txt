vlight_add_test(interop_tests
  SOURCES lp_test.cpp rti_formats_test.cpp
  LIBS vlight::interop ${OpenCV_LIBS} OpenImageIO::OpenImageIO
  LABELS unit)
