# The Python module vlight (issue 15): pybind11 bindings over libvlight.so (sdk/). Built into
# build/python/ (PYTHONPATH=build/python) and installed into PREFIX/${VLIGHT_PYTHON_INSTALL_DIR}.
pybind11_add_module(vlight_python MODULE
  src/capture.cpp
  src/evaluate.cpp
  src/module.cpp
  src/package.cpp
  src/relighter.cpp)
target_link_libraries(vlight_python PRIVATE vlight::vlight Python3::NumPy TBB::tbb)
# The installed module finds libvlight.so relative to itself (a moved prefix keeps working): from
# PREFIX/${VLIGHT_PYTHON_INSTALL_DIR} to PREFIX/${CMAKE_INSTALL_LIBDIR}.
include(GNUInstallDirs)
set(_py_dir "${VLIGHT_PYTHON_INSTALL_DIR}")
if(NOT IS_ABSOLUTE "${_py_dir}")
  set(_py_dir "${CMAKE_INSTALL_PREFIX}/${_py_dir}")
endif()
file(RELATIVE_PATH _to_lib "${_py_dir}" "${CMAKE_INSTALL_FULL_LIBDIR}")
set_target_properties(vlight_python PROPERTIES
  OUTPUT_NAME vlight
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python
  INSTALL_RPATH "$ORIGIN/${_to_lib}")
vlight_apply_common(vlight_python)
install(TARGETS vlight_python LIBRARY DESTINATION ${VLIGHT_PYTHON_INSTALL_DIR})
