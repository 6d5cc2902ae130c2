// Fuzz the dataset manifest parser: never a crash, a hang or a sanitizer report; a manifest it
// accepts serialises to one it accepts again, with the same lights.
#include <cstdint>
#include <cstdlib>
#include <string>

#include "vlight/lightfield/package.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vlight::lightfield;
  Manifest m;
  auto problems =
      parse_manifest(std::string(reinterpret_cast<const char*>(data), size), "fuzz", &m);
  if (problems.empty()) {
    Manifest again;
    if (!parse_manifest(manifest_to_json(m), "fuzz", &again).empty() ||
        again.lights.size() != m.lights.size() || again.camera.width != m.camera.width)
      std::abort();
  }
  return 0;
}
