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
find_package(OpenCV CONFIG REQUIRED COMPONENTS core imgproc)
find_package(glm CONFIG REQUIRED)
find_package(embree 3 CONFIG REQUIRED)
find_package(TBB CONFIG REQUIRED)
find_package(nlohmann_json CONFIG REQUIRED)
find_package(CLI11 CONFIG REQUIRED)
find_package(tinyobjloader CONFIG REQUIRED)
find_package(OpenSSL REQUIRED)  # SHA-256 of package files (libcrypto)

if(VLIGHT_BUILD_TESTS)
  find_package(GTest CONFIG REQUIRED)
  include(GoogleTest)
endif()
if(VLIGHT_BUILD_BENCH)
  find_package(benchmark CONFIG REQUIRED)
endif()
