# libFuzzer targets for every parser of outside input (built with clang: -DVLIGHT_BUILD_FUZZ=ON).
# Each runs for a bounded number of inputs as a CTest test labelled `fuzz`, starting from the
# seed corpus in corpus/ (new inputs go to the build directory, never into the source tree).
set(VLIGHT_FUZZ_RUNS 50000 CACHE STRING "Inputs each fuzz test runs")
foreach(name manifest lp pose_path rti_model osc modes_input exr)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE vlight::lightfield vlight::interop vlight::viewer vlight::modes)
  target_compile_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  vlight_apply_common(fuzz_${name})
  set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${name})
  if(name STREQUAL "pose_path")
    set(seeds ${CMAKE_CURRENT_SOURCE_DIR}/corpus/pose)
  endif()
  set(work ${CMAKE_CURRENT_BINARY_DIR}/corpus_${name})
  set(runs ${VLIGHT_FUZZ_RUNS})
  if(name STREQUAL "exr")  # each input goes through OpenEXR too: ~6 ms each under ASan
    math(EXPR runs "${VLIGHT_FUZZ_RUNS} / 5")
  endif()
  add_test(NAME fuzz_${name}
    COMMAND ${CMAKE_COMMAND} -E env ASAN_OPTIONS=detect_leaks=1
            $<TARGET_FILE:fuzz_${name}> -runs=${runs} -max_len=8192 -seed=1 ${work} ${seeds})
  set_tests_properties(fuzz_${name} PROPERTIES LABELS fuzz TIMEOUT 600
    FIXTURES_REQUIRED fuzz_dirs)
endforeach()
add_test(NAME fuzz_make_dirs COMMAND ${CMAKE_COMMAND} -E make_directory
  ${CMAKE_CURRENT_BINARY_DIR}/corpus_manifest ${CMAKE_CURRENT_BINARY_DIR}/corpus_lp
  ${CMAKE_CURRENT_BINARY_DIR}/corpus_pose_path ${CMAKE_CURRENT_BINARY_DIR}/corpus_rti_model
  ${CMAKE_CURRENT_BINARY_DIR}/corpus_osc ${CMAKE_CURRENT_BINARY_DIR}/corpus_modes_input
  ${CMAKE_CURRENT_BINARY_DIR}/corpus_exr)
set_tests_properties(fuzz_make_dirs PROPERTIES FIXTURES_SETUP fuzz_dirs LABELS fuzz)
