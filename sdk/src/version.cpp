#include "vlight/version.h"

namespace vlight {

const char* version() { return VLIGHT_VERSION; }

}  // namespace vlight
