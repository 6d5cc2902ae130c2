// vlight's run-time modules: shared objects that only the commands needing a heavy library
// load, on first use (issue 14): libvlight-oiio.so (images other than OpenEXR,
// foreign_images.h) and libvlight-video.so (filmed frames, modes). Each exports one function
// returning a table of entry points built by the same CMake project.
#pragma once

#include "vlight/lightfield/expected.h"

namespace vlight::lightfield::detail {

// The function `symbol` of module `file_name` (e.g. "libvlight-oiio.so"), loaded once per name
// and kept for the life of the process (thread-safe). Looked for in $VLIGHT_MODULE_DIR, then
// beside libvlight.so in vlight/ when this code runs from it (sdk/: another project's program,
// the Python module), then beside the running program in ../lib/vlight, then in the build
// tree's lib/vlight (tests, benches); an error names the module and every folder looked in.
Expected<void*> module_function(const char* file_name, const char* symbol);

}  // namespace vlight::lightfield::detail
