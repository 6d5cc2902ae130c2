# The Python module's tests (pytest, Debian's python3-pytest), one CTest test per file, run on
# the module in the build tree (build/python) against the vlight program of the same build.
foreach(suite IN ITEMS module equals_cli)
  add_test(NAME python_${suite}
    COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider
            --basetemp=${CMAKE_CURRENT_BINARY_DIR}/tmp_${suite}
            ${CMAKE_CURRENT_SOURCE_DIR}/test_${suite}.py)
  set(env "PYTHONPATH=${PROJECT_BINARY_DIR}/python" "PYTHONDONTWRITEBYTECODE=1"
          "VLIGHT_EXE=$<TARGET_FILE:vlight>")
  if(TARGET vlight-neural-train)
    list(APPEND env "VLIGHT_NEURAL_TRAINER=$<TARGET_FILE:vlight-neural-train>")
  endif()
  set_tests_properties(python_${suite} PROPERTIES
    LABELS "integration;python" TIMEOUT 900 ENVIRONMENT "${env}")
endforeach()
