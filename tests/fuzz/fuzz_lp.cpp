// Fuzz the RTI .lp parser: never a crash; every accepted direction is a unit vector.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "vlight/interop/lp.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto lp =
      vlight::interop::parse_lp(std::string(reinterpret_cast<const char*>(data), size), "fuzz.lp");
  if (lp.ok())
    for (const auto& e : lp->entries)
      if (!(std::abs(glm::length(e.direction) - 1.0) < 1e-9)) std::abort();
  return 0;
}
