// Fuzz vlight's OpenEXR reading (exr_file.h: its fast path for the ZIP scanline files it writes,
// OpenEXR for the rest): never a crash, and an accepted image has the pixels its size says.
#include <cstdint>
#include <cstdlib>

#include "vlight/lightfield/image.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  constexpr int64_t kMaxPixels = 1 << 16;  // small: a fuzzed header may claim any size
  auto half = vlight::lightfield::decode_exr_half("fuzz.exr", data, size, kMaxPixels);
  if (half.ok() && half->pixels.size() != size_t(half->width) * half->height * half->channels)
    std::abort();
  auto full = vlight::lightfield::decode_exr("fuzz.exr", data, size, kMaxPixels);
  if (full.ok() && full->pixels.size() != size_t(full->width) * full->height * full->channels)
    std::abort();
  if (half.ok() != full.ok()) std::abort();
  return 0;
}
