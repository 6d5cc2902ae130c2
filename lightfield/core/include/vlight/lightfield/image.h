// Images: interleaved channels, row-major, top row first, no padding. Pixel values are
// scene-linear (Rec.709 primaries) unless a function says otherwise.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/limits.h"

namespace vlight::lightfield {

struct Image {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<float> pixels;  // width * height * channels

  Image() = default;
  Image(int w, int h, int c, float fill = 0.0f)
      : width(w), height(h), channels(c), pixels(size_t(w) * h * c, fill) {}
  size_t size() const { return pixels.size(); }
  bool empty() const { return pixels.empty(); }
  float* row(int y) { return pixels.data() + size_t(y) * width * channels; }
  const float* row(int y) const { return pixels.data() + size_t(y) * width * channels; }
  float& at(int x, int y, int c) { return pixels[(size_t(y) * width + x) * channels + c]; }
  float at(int x, int y, int c) const { return pixels[(size_t(y) * width + x) * channels + c]; }
};

// IEEE 754 binary16 bit patterns, as stored in the package's half-float OpenEXR files.
struct HalfImage {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::vector<uint16_t> pixels;

  size_t size() const { return pixels.size(); }
  size_t bytes() const { return pixels.size() * sizeof(uint16_t); }
};

float half_to_float(uint16_t h);
uint16_t float_to_half(float f);
// The same over n values (F16C, 8 at a time, where the CPU has it): out[i] = convert(in[i]),
// bit for bit as the scalar ones but for NaN payloads (F16C quiets a signalling NaN).
void half_to_float(const uint16_t* in, size_t n, float* out);
void float_to_half(const float* in, size_t n, uint16_t* out);
HalfImage to_half(const Image& image);
Image to_float(const HalfImage& image);

struct ImageHeader {
  int width = 0;
  int height = 0;
  int channels = 0;
  std::string format;  // "openexr", "png", ...
  // EXIF exposure, 0 where the file does not say.
  double exposure_time_s = 0.0;
  double f_number = 0.0;
  double iso = 0.0;
};

// Reads only the header. Fails on unreadable files.
Expected<ImageHeader> read_image_header(const std::filesystem::path& file);

// Reads any format OpenImageIO reads, as float, refusing (before decoding) an image whose
// declared size exceeds max_pixels. Values are as stored (EXR: linear; PNG: display-encoded).
// OpenEXR is read by OpenEXR itself; other formats load the OpenImageIO module on first use
// (detail/foreign_images.h), whose absence is an error naming where it was looked for.
Expected<Image> read_image(const std::filesystem::path& file, int64_t max_pixels = kMaxImagePixels);
Expected<HalfImage> read_half_image(const std::filesystem::path& file,
                                    int64_t max_pixels = kMaxImagePixels);
// read_image into *out, reusing its memory and *file_bytes' (an EXR's bytes) when they are large
// enough: a loop over many photographs of one size then allocates (and page-faults) nothing
// after the first. *out is unspecified after a failure.
Status read_image_into(const std::filesystem::path& file, int64_t max_pixels, Image* out,
                       std::vector<char>* file_bytes);
// An OpenEXR file's bytes, read whole (to hash them too), decoded as read_image would; `name`
// names it in errors.
Expected<Image> decode_exr(const std::string& name, const void* data, size_t size,
                           int64_t max_pixels = kMaxImagePixels);
Expected<HalfImage> decode_exr_half(const std::string& name, const void* data, size_t size,
                                    int64_t max_pixels = kMaxImagePixels);

enum class ExrPixelType { kHalf, kFloat };

// Writes scene-linear OpenEXR (lossless ZIP compression). Written to a temporary sibling and
// renamed into place, so an existing file is replaced whole or not at all.
Status write_exr(const std::filesystem::path& file, const Image& image,
                 ExrPixelType type = ExrPixelType::kHalf, bool sync = false);

// Writes 8-bit PNG. `display_encoded` already holds display-referred values in [0, 1].
Status write_png_display(const std::filesystem::path& file, const Image& display_encoded);

// Writes 8-bit PNG of raw 8-bit data (channels 1, 3 or 4).
Status write_png8(const std::filesystem::path& file, int width, int height, int channels,
                  const std::vector<uint8_t>& data);

// Box-filtered resize, any channel count: each output pixel the area-weighted mean of the input
// pixels its footprint covers (upscaling: a one-input-pixel footprint, a linear blend).
Image resize(const Image& image, int width, int height);
// Thumbnails (all the same size) tiled row by row, `columns` wide, with `gap` pixels of
// `background` between and around them.
Image tile_images(const std::vector<Image>& thumbs, int columns, int gap, float background);

}  // namespace vlight::lightfield
