# Small helpers so that every module is declared the same way (after COLMAP's CMakeHelper).

set(VLIGHT_WARNINGS -Wall -Wextra)

function(vlight_apply_common target)
  target_compile_options(${target} PRIVATE ${VLIGHT_WARNINGS})
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # Position-independent code (CMAKE_POSITION_INDEPENDENT_CODE) without GCC's assumption that a
    # function may be replaced at load time: calls within a library stay inlinable, as in an
    # executable. vlight never interposes its own functions.
    target_compile_options(${target} PRIVATE -fno-semantic-interposition)
  endif()
  if(VLIGHT_BUILD_FUZZ)
    # Coverage instrumentation for libFuzzer in every library the fuzz targets link.
    target_compile_options(${target} PRIVATE -fsanitize=fuzzer-no-link)
  endif()
  if(VLIGHT_SANITIZE)
    # No recovery: a sanitizer report fails the test that triggered it.
    target_compile_options(${target} PRIVATE -fsanitize=${VLIGHT_SANITIZE} -fno-sanitize-recover=all
                           -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=${VLIGHT_SANITIZE} -fno-sanitize-recover=all)
  endif()
endfunction()

# vlight_add_library(NAME SOURCES ... PUBLIC_LIBS ... PRIVATE_LIBS ...)
# Creates target vlight_NAME with public headers in NAME/include.
function(vlight_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LIBS;PRIVATE_LIBS" ${ARGN})
  add_library(vlight_${name} STATIC ${ARG_SOURCES})
  add_library(vlight::${name} ALIAS vlight_${name})
  target_include_directories(vlight_${name}
    PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
  target_link_libraries(vlight_${name} PUBLIC ${ARG_PUBLIC_LIBS} PRIVATE ${ARG_PRIVATE_LIBS})
  vlight_apply_common(vlight_${name})
endfunction()

# vlight_add_test(NAME SOURCES ... LIBS ... LABELS ...)
# One GoogleTest binary per module; each test case is registered with CTest and labelled.
function(vlight_add_test name)
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} vlight_test_main)
  vlight_apply_common(${name})
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 600)
  endif()
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT}
    DISCOVERY_TIMEOUT 60)
endfunction()

# vlight_add_bench(NAME SOURCES ... LIBS ...)
function(vlight_add_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_LIBS} benchmark::benchmark)
  vlight_apply_common(${name})
endfunction()
