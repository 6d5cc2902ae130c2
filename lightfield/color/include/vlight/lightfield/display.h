// Display-referred output: scene-linear Rec.709 to sRGB for the screen and for PNG files,
// through OpenColorIO (colour's other half, beside color.h's input conversion).
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"

namespace vlight::lightfield {

// Scene-linear Rec.709 -> display-referred sRGB, through OpenColorIO: the config named by
// $OCIO when set (scene_linear role -> its default display and view), otherwise a raw config
// with the sRGB transfer function built in code (OCIO 2.1 ships no built-in configs).
class DisplayTransform {
 public:
  static Expected<DisplayTransform> create();
  DisplayTransform(DisplayTransform&&) noexcept;
  DisplayTransform& operator=(DisplayTransform&&) noexcept;
  ~DisplayTransform();

  std::string description() const;
  // In place on interleaved RGB floats; results clamped to [0, 1], NaN -> 0.
  void apply(Image& rgb) const;
  // To 8-bit, rounding; `out` resized to width * height * 3.
  void to_srgb8(const Image& linear_rgb, std::vector<uint8_t>* out) const;
  // The viewer's per-frame path: to 8-bit RGBA (alpha 255) into `out`, width * height * 4 bytes,
  // rows top to bottom. When the transform works per channel (the built-in curve, most display
  // views) a table over half-float inputs stands in for it: within 1 code value of to_srgb8.
  void to_rgba8(const Image& linear_rgb, uint8_t* out) const;
  bool per_channel() const;  // to_rgba8 uses the table

 private:
  struct Impl;
  explicit DisplayTransform(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// Writes by extension: .exr scene-linear half; .png display-referred sRGB through the display
// transform (display.h).
Status write_image(const std::filesystem::path& file, const Image& linear);

}  // namespace vlight::lightfield
