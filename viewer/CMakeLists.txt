# vlight_viewer: the viewer's window-free parts: the input logic (mouse, keys -> pose and view
# settings), the OSC tracker receiver and the session (frames, methods, background loading).
vlight_add_library(viewer
  SOURCES
    src/controller.cpp
    src/osc.cpp
    src/session.cpp
  PUBLIC_LIBS
    vlight::lightfield
    glm::glm
  PRIVATE_LIBS
    vlight::modes
    PkgConfig::LIBLO
    TBB::tbb
    Threads::Threads)

# vlight_viewer_window: the GLFW / OpenGL 3.3 window and its overlay. GLSL lives in shaders/ and
# is embedded at build time.
if(VLIGHT_BUILD_VIEWER)
  set(shader_headers)
  foreach(shader frame.vert frame.frag)
    string(REPLACE "." "_" stem ${shader})
    string(REPLACE "_" ";" parts ${stem})
    set(symbol "k")
    foreach(p ${parts})
      string(SUBSTRING ${p} 0 1 first)
      string(TOUPPER ${first} first)
      string(SUBSTRING ${p} 1 -1 rest)
      string(APPEND symbol ${first}${rest})
    endforeach()
    set(out ${CMAKE_CURRENT_BINARY_DIR}/generated/${stem}_glsl.h)
    add_custom_command(OUTPUT ${out}
      COMMAND ${CMAKE_COMMAND} -DINPUT=${CMAKE_CURRENT_SOURCE_DIR}/shaders/${shader}.glsl
              -DOUTPUT=${out} -DNAME=${symbol}Glsl -P ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
      DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/${shader}.glsl ${PROJECT_SOURCE_DIR}/cmake/EmbedText.cmake
      VERBATIM)
    list(APPEND shader_headers ${out})
  endforeach()
  vlight_add_library(viewer_window
    SOURCES
      src/window.cpp
      ${shader_headers}
    PUBLIC_LIBS
      vlight::viewer
    PRIVATE_LIBS
      glfw
      PkgConfig::EPOXY
      PkgConfig::IMGUI
      ${CMAKE_DL_LIBS})
  target_include_directories(vlight_viewer_window PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated
                             ${IMGUI_INCLUDEDIR}/backends)
endif()
