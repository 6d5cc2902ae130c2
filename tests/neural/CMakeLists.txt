# The neural trainer end to end (issue 18): built only where vlight-neural-train is (libtorch).
vlight_add_test(neural_tests
  SOURCES neural_train_test.cpp
  LIBS vlight::lightfield nlohmann_json::nlohmann_json
  LABELS integration)
target_compile_definitions(neural_tests PRIVATE
  VLIGHT_BINARY="$<TARGET_FILE:vlight>" VLIGHT_NEURAL_TRAINER="$<TARGET_FILE:vlight-neural-train>")
add_dependencies(neural_tests vlight vlight-neural-train)
