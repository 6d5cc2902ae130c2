// Fuzz the tracker's OSC packet decoders (light and object): never a crash or a sanitizer report; a
// pose it accepts is finite, with a unit direction and a cone in (0, 90) degrees.
#include <cmath>
#include <cstdint>
#include <cstdlib>

#include "vlight/viewer/osc.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto pose = vlight::viewer::parse_osc_light(data, size);
  if (pose.ok()) {
    const auto& p = *pose;
    if (!std::isfinite(p.position.x + p.position.y + p.position.z)) std::abort();
    if (std::abs(glm::length(p.direction) - 1.0) > 1e-9) std::abort();
    if (p.cone_deg && !(*p.cone_deg > 0 && *p.cone_deg < 90)) std::abort();
  }
  auto object = vlight::viewer::parse_osc_object(data, size);
  if (object.ok()) {
    const auto& o = *object;
    if (!std::isfinite(o.position.x + o.position.y + o.position.z + o.rotation_deg.x +
                       o.rotation_deg.y + o.rotation_deg.z))
      std::abort();
  }
  return 0;
}
