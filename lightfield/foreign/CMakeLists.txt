# libvlight-oiio.so: OpenImageIO behind image.h's foreign path (detail/foreign_images.h),
# a module that lightfield core loads with dlopen the first time an image is not OpenEXR. Only
# it links OpenImageIO, so that a command never meeting such an image starts without OIIO's
# 260 shared libraries (issue 14). Self-contained: it uses lightfield's headers, not its code.
add_library(vlight-oiio MODULE src/oiio_module.cpp src/jpeg_check.cpp)
target_include_directories(vlight-oiio PRIVATE
  ${CMAKE_CURRENT_SOURCE_DIR}/src ${PROJECT_SOURCE_DIR}/lightfield/core/include)
target_link_libraries(vlight-oiio PRIVATE OpenImageIO::OpenImageIO JPEG::JPEG)
set_target_properties(vlight-oiio PROPERTIES
  LIBRARY_OUTPUT_DIRECTORY ${VLIGHT_MODULE_OUTPUT_DIR}
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON)
vlight_apply_common(vlight-oiio)
