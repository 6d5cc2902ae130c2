# Reliability (issue 17): what a hostile or careless user can do to vlight's outputs and inputs:
# a full disk (a file-size limit on the child), writes into a package, overflowing directions,
# values beyond the half-float range. Each case asserts the exit code, the message, and that
# nothing good was lost.
vlight_add_test(reliability_tests
  SOURCES reliability_test.cpp
  LIBS vlight::lightfield vlight::interop nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO
  LABELS integration)
target_compile_definitions(reliability_tests PRIVATE VLIGHT_BINARY="$<TARGET_FILE:vlight>")
add_dependencies(reliability_tests vlight)
