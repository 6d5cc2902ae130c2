// Fuzz the geometry-based modes' outside inputs: object-pose CSV, projector and camera-intrinsics
// JSON. Never a crash; what is accepted is finite and usable. The first byte picks the parser.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "vlight/modes/modes.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  auto finite = [](const glm::dvec3& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
  };
  switch (data[0] % 3) {
    case 0: {
      auto poses = vlight::modes::parse_object_poses(text, "fuzz.csv");
      if (poses.ok())
        for (const auto& p : *poses)
          if (!finite(p.position) || !finite(p.rotation_deg)) std::abort();
      break;
    }
    case 1: {
      auto p = vlight::modes::parse_projector(text, "fuzz.json");
      if (p.ok() && (!finite(p->light.position) ||
                     !(std::abs(glm::length(p->light.direction) - 1.0) < 1e-9) ||
                     !(p->camera.fx > 0) || p->camera.width < 1))
        std::abort();
      break;
    }
    default: {
      auto c = vlight::modes::parse_intrinsics(text, "fuzz.json");
      if (c.ok() && (!(c->fx > 0) || !(c->fy > 0) || c->width < 1 || c->height < 1)) std::abort();
    }
  }
  return 0;
}
