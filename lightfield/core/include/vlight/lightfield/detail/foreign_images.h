// Images in formats other than OpenEXR (PNG, JPEG, TIFF, ... read), through
// OpenImageIO in a module of its own, libvlight-oiio.so (lightfield/foreign), loaded on first
// use: a command that never meets such a file never loads OpenImageIO's 260 libraries (issue
// 14). Lightfield's internal detail: image.h is the interface.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"

namespace vlight::lightfield::detail {

struct ForeignHeader {
  int width = 0, height = 0, channels = 0;
  std::string format;  // OpenImageIO's name: "png", "jpeg", "tiff", ...
  double exposure_time_s = 0, f_number = 0, iso = 0;
};

// The module's entry points. Errors are returned without the file's name (the caller adds it).
// The same compiler and standard library build both sides (one CMake project).
struct ForeignImageIO {
  int version;  // kForeignImageIOVersion
  // The header; with `pixels` non-null also the pixels, float (`half` false, into *floats) or
  // half (into *halves), refusing a declared size over max_pixels before decoding.
  std::string (*read)(const std::string& file, int64_t max_pixels, bool half, ForeignHeader* header,
                      std::vector<float>* floats, std::vector<uint16_t>* halves);
};
inline constexpr int kForeignImageIOVersion = 1;

// The module, loaded once (thread-safe; modules.h); an error names what is missing and where
// it looked.
Expected<const ForeignImageIO*> foreign_image_io();

}  // namespace vlight::lightfield::detail

// The module's one exported symbol.
extern "C" const vlight::lightfield::detail::ForeignImageIO* vlight_foreign_image_io();
