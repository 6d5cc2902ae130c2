# libvlight.so and the installed CMake package (issue 15). The modules' static libraries are
# linked whole into one shared library, so that another project (find_package(vlight)) and the
# Python module (python/) use vlight without its private dependencies: those are the shared
# library's own (DT_NEEDED), never the consumer's. The vlight program keeps linking the static
# libraries (one file to load at start-up). The viewer's window is not part of it.
include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(VLIGHT_SDK_MODULES
  lightfield_core lightfield_color lightfield_database lightfield_compositor lightfield_methods
  interop capture eval modes)

add_library(vlight_shared SHARED src/version.cpp)
# Every module's objects are the library's own; linking the modules' archives as well brings in
# their private dependencies (their members are never pulled: the objects define everything).
add_library(vlight::vlight ALIAS vlight_shared)
target_compile_definitions(vlight_shared PRIVATE VLIGHT_VERSION="${PROJECT_VERSION}")
set(_vlight_include_dirs ${CMAKE_CURRENT_SOURCE_DIR}/include)
set(_vlight_whole)
foreach(m IN LISTS VLIGHT_SDK_MODULES)
  list(APPEND _vlight_whole vlight_${m})
  target_sources(vlight_shared PRIVATE $<TARGET_OBJECTS:vlight_${m}>)
  get_target_property(dirs vlight_${m} INTERFACE_INCLUDE_DIRECTORIES)
  foreach(d IN LISTS dirs)
    if(d MATCHES "^${PROJECT_SOURCE_DIR}/")  # the module's include/, not a dependency's
      list(APPEND _vlight_include_dirs ${d})
    endif()
  endforeach()
endforeach()
list(REMOVE_DUPLICATES _vlight_include_dirs)
foreach(d IN LISTS _vlight_include_dirs)
  target_include_directories(vlight_shared PUBLIC $<BUILD_INTERFACE:${d}>)
endforeach()
target_include_directories(vlight_shared PUBLIC
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  $<BUILD_INTERFACE:${OpenCV_INCLUDE_DIRS}>)  # interop's header-only OpenCV bridge (build tree)
target_link_libraries(vlight_shared
  PRIVATE ${_vlight_whole}
  PUBLIC glm::glm nlohmann_json::nlohmann_json)
set_target_properties(vlight_shared PROPERTIES
  OUTPUT_NAME vlight
  EXPORT_NAME vlight
  VERSION ${PROJECT_VERSION}
  SOVERSION ${PROJECT_VERSION_MAJOR}
  LIBRARY_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/lib)
# The run-time modules sit in lib/vlight beside it, where detail/modules.h looks.
add_dependencies(vlight_shared vlight-oiio vlight-video)
vlight_apply_common(vlight_shared)

# Where the Python module is installed, relative to the prefix (PYTHONPATH=PREFIX/this).
if(NOT DEFINED VLIGHT_PYTHON_INSTALL_DIR)
  if(DEFINED Python3_VERSION_MAJOR)
    set(VLIGHT_PYTHON_INSTALL_DIR
      "${CMAKE_INSTALL_LIBDIR}/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages")
  else()
    set(VLIGHT_PYTHON_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/python3/site-packages")
  endif()
endif()
set(VLIGHT_PYTHON_INSTALL_DIR "${VLIGHT_PYTHON_INSTALL_DIR}" PARENT_SCOPE)

install(TARGETS vlight_shared EXPORT vlightTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS vlight RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
if(TARGET vlight-neural-train)
  install(TARGETS vlight-neural-train RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
install(TARGETS vlight-oiio vlight-video LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}/vlight)
foreach(d IN LISTS _vlight_include_dirs)
  install(DIRECTORY ${d}/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.h")
endforeach()
install(EXPORT vlightTargets NAMESPACE vlight:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vlight)
configure_package_config_file(vlightConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/vlightConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vlight)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/vlightConfigVersion.cmake
  COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/vlightConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/vlightConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/vlight)
