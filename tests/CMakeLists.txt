# A shared GoogleTest main that seeds randomness from VLIGHT_TEST_SEED (default fixed).
add_library(vlight_test_main STATIC test_main.cpp)
target_link_libraries(vlight_test_main PUBLIC GTest::gtest GTest::gmock)
target_include_directories(vlight_test_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(vlight_test_main PUBLIC
  VLIGHT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  VLIGHT_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")

add_subdirectory(lightfield)
if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/capture/CMakeLists.txt)
  add_subdirectory(capture)
endif()
add_subdirectory(interop)
add_subdirectory(eval)
add_subdirectory(modes)
add_subdirectory(viewer)
add_subdirectory(apps)
add_subdirectory(reliability)
if(TARGET vlight-neural-train)
  add_subdirectory(neural)
endif()
