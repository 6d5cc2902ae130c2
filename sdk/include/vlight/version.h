// The version of the vlight library a program runs with (libvlight.so, sdk/).
#pragma once

namespace vlight {

// "MAJOR.MINOR.PATCH", the CMake project's version.
const char* version();

}  // namespace vlight
