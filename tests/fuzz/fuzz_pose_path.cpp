// Fuzz the flashlight pose-path CSV parser: never a crash; accepted poses are finite.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string>

#include "vlight/lightfield/pose_path.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  auto poses = vlight::lightfield::parse_pose_path(
      std::string(reinterpret_cast<const char*>(data), size), "fuzz.csv");
  if (poses.ok())
    for (const auto& p : *poses)
      for (int k = 0; k < 3; ++k)
        if (!std::isfinite(p.position[k]) || !std::isfinite(p.direction[k])) std::abort();
  return 0;
}
