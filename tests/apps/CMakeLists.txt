# End-to-end tests of the `vlight` command line: exit codes, messages, --json reports, files.
vlight_add_test(cli_tests
  SOURCES cli_test.cpp
  LIBS vlight::lightfield nlohmann_json::nlohmann_json OpenImageIO::OpenImageIO
  LABELS integration)
target_compile_definitions(cli_tests PRIVATE VLIGHT_BINARY="$<TARGET_FILE:vlight>")
add_dependencies(cli_tests vlight)

# The geometry-based shadow modes (`vlight rv`, `vlight vr`), end to end.
vlight_add_test(modes_cli_tests
  SOURCES modes_cli_test.cpp
  LIBS vlight::lightfield nlohmann_json::nlohmann_json
  LABELS integration)
target_compile_definitions(modes_cli_tests PRIVATE VLIGHT_BINARY="$<TARGET_FILE:vlight>")
add_dependencies(modes_cli_tests vlight)
