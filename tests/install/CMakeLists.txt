# The installed CMake package (issue 15): install into a temporary prefix, build the C++ consumer
# example (samples/cpp_consumer) against it with find_package, run it, and run the Python example
# from the prefix (tests/install/install_test.sh).
add_test(NAME install_consumer
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/install_test.sh ${PROJECT_BINARY_DIR}
          ${PROJECT_SOURCE_DIR} ${Python3_EXECUTABLE})
set_tests_properties(install_consumer PROPERTIES LABELS "integration;python" TIMEOUT 900)
