# Every external dependency of vlight is found here, and only here. All come from Debian 12
# packages installed by scripts/install-deps.sh.

find_package(Threads REQUIRED)
find_package(PkgConfig REQUIRED)

find_package(OpenImageIO CONFIG REQUIRED)
find_package(OpenEXR CONFIG REQUIRED)
# OpenColorIO 2.1's CMake config on Debian 12 is broken; pkg-config works.
pkg_check_modules(OCIO REQUIRED IMPORTED_TARGET OpenColorIO)
# flann::flann_cpp needs liblz4 (its headers include lz4.h).
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
find_package(flann CONFIG REQUIRED)
find_package(OpenCV CONFIG REQUIRED COMPONENTS core imgproc video videoio)  # video: optical flow (flow); videoio: filmed frames (modes' video module only)
# OpenImageIO and OpenCV's videoio load ~250 shared libraries between them (0.5 s, 130 MB at
# every start): only the modules lightfield/foreign and modes/video link them (issue 14).
find_package(glm CONFIG REQUIRED)
find_package(embree 3 CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(tinyobjloader CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)  # SHA-256 of package files (libcrypto)
find_package(JPEG REQUIRED)  # libjpeg-turbo: a JPEG's data checked whole before OIIO decodes it
find_package(PNG REQUIRED)  # render's PNG frames, without OpenImageIO
# libdeflate: the package's ZIP-compressed EXRs inflated about 3x faster than zlib (exr_file.cpp).
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# PLplot (C API) draws the eval module's accuracy-against-speed chart; PNGs come from the pngcairo
# device (plplot-driver-cairo), loaded at run time.
pkg_check_modules(PLPLOT REQUIRED IMPORTED_TARGET plplot)
set(VLIGHT_PLPLOT_TARGET PkgConfig::PLPLOT)
# PLplot looks for its data files (fonts, default palettes) in $PLPLOT_LIB, then in the current
# directory, then in its install location; vlight sets $PLPLOT_LIB (when unset) to this directory
# so that charts do not depend on the current directory.
get_filename_component(VLIGHT_PLPLOT_ROOT "${PLPLOT_INCLUDEDIR}/../.." ABSOLUTE)
find_path(VLIGHT_PLPLOT_DATA_DIR plxtnd5.fnt
  PATHS "${VLIGHT_PLPLOT_ROOT}/share" /usr/share /usr/local/share
  PATH_SUFFIXES "plplot${PLPLOT_VERSION}" NO_DEFAULT_PATH)
if(VLIGHT_PLPLOT_DATA_DIR)
  set_property(TARGET PkgConfig::PLPLOT APPEND PROPERTY
    INTERFACE_COMPILE_DEFINITIONS "VLIGHT_PLPLOT_DATA_DIR=\"${VLIGHT_PLPLOT_DATA_DIR}\"")
else()
  message(WARNING "PLplot's data directory (plxtnd5.fnt) not found; charts may depend on the "
                  "current directory")
endif()

# liblo decodes the tracker's OSC messages (the viewer's protocol).
pkg_check_modules(LIBLO REQUIRED IMPORTED_TARGET liblo)

# The viewer's window: GLFW, OpenGL through libepoxy, the Dear ImGui overlay (Debian's static
# libimgui with its GLFW and OpenGL 3 backends).
if(VLIGHT_BUILD_VIEWER)
  find_package(glfw3 CONFIG REQUIRED)
  pkg_check_modules(EPOXY REQUIRED IMPORTED_TARGET epoxy)
  pkg_check_modules(IMGUI REQUIRED IMPORTED_TARGET imgui)
endif()

if(VLIGHT_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  include(GoogleTest)
endif()
if(VLIGHT_BUILD_BENCH)
  find_package(benchmark CONFIG REQUIRED)
endif()

# The Python module (python/): Debian's interpreter, its headers, numpy and pybind11 (python3-dev,
# python3-numpy, pybind11-dev). Debian's /usr/bin/python3 is the one with python3-numpy, so it is
# preferred over whatever python3 comes first on PATH (a pyenv shim, a virtual environment).
if(VLIGHT_BUILD_PYTHON AND NOT VLIGHT_SANITIZE AND NOT VLIGHT_BUILD_FUZZ)
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module NumPy)
  set(PYBIND11_FINDPYTHON ON)
  find_package(pybind11 CONFIG QUIET)
  if(NOT Python3_FOUND OR NOT pybind11_FOUND)
    message(FATAL_ERROR "The Python module needs python3-dev, python3-numpy and pybind11-dev "
                        "(scripts/install-deps.sh installs them); -DVLIGHT_BUILD_PYTHON=OFF builds "
                        "without it")
  endif()
endif()
