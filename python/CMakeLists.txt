# The Python module vlight (issue 15): pybind11 bindings over libvlight.so (sdk/). Built into
# build/python/ (PYTHONPATH=build/python) and installed into PREFIX/${VLIGHT_PYTHON_INSTALL_DIR}.
pybind11_add_module(vlight_python MODULE
  src/capture.cpp
  src/evaluate.cpp
  src/module.cpp
  src/package.cpp
  src/relighter.cpp)
target_link_libraries(vlight_python PRIVATE vlight::vlight Python3::NumPy TBB::tbb)
set_target_properties(vlight_python PROPERTIES
  OUTPUT_NAME vlight
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/python
  # From PREFIX/lib/pythonX.Y/site-packages to PREFIX/lib, where libvlight.so is installed.
  INSTALL_RPATH "$ORIGIN/../..")
vlight_apply_common(vlight_python)
install(TARGETS vlight_python LIBRARY DESTINATION ${VLIGHT_PYTHON_INSTALL_DIR})
