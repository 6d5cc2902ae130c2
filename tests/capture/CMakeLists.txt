# Capture module tests: planning (grids, domes), scene parsing and the synthetic renderer (point
# and distant lights) (unit), and synthesis into a package checked by lightfield (integration).
vlight_add_test(capture_tests
  SOURCES calibrate_unit_test.cpp dome_test.cpp ingest_test.cpp plan_test.cpp scene_test.cpp
          synth_test.cpp
  LIBS vlight::capture nlohmann_json::nlohmann_json
  LABELS unit)
vlight_add_test(capture_integration_tests
  SOURCES synth_package_test.cpp
  LIBS vlight::capture
  LABELS integration)
vlight_add_test(relight_accuracy_tests
  SOURCES relight_accuracy_test.cpp
  LIBS vlight::capture vlight::eval
  LABELS integration)
vlight_add_test(rti_icon_tests
  SOURCES rti_icon_test.cpp
  LIBS vlight::capture vlight::eval
  LABELS integration)
vlight_add_test(calibrate_tests
  SOURCES calibrate_test.cpp
  LIBS vlight::capture vlight::eval
  LABELS integration)
