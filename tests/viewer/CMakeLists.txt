vlight_add_test(viewer_tests
  SOURCES controller_test.cpp osc_test.cpp session_test.cpp
  LIBS vlight::viewer vlight::modes PkgConfig::LIBLO
  LABELS unit)

# `vlight view` in a real window (needs an X display: test.sh starts Xvfb).
if(VLIGHT_BUILD_VIEWER)
  vlight_add_test(viewer_window_tests
    SOURCES window_test.cpp
    LIBS vlight::lightfield PkgConfig::LIBLO nlohmann_json::nlohmann_json
    LABELS display)
  target_compile_definitions(viewer_window_tests PRIVATE VLIGHT_BINARY="$<TARGET_FILE:vlight>")
  add_dependencies(viewer_window_tests vlight)
endif()
