#include "vlight/lightfield/image.h"

#include <Imath/half.h>
#include <png.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <string>
#include <type_traits>

#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/detail/foreign_images.h"
#include "vlight/lightfield/exr_file.h"
#include "vlight/lightfield/file_io.h"

namespace vlight::lightfield {
namespace fs = std::filesystem;

float half_to_float(uint16_t h) {
  Imath::half v;
  v.setBits(h);
  return float(v);
}

uint16_t float_to_half(float f) { return Imath::half(f).bits(); }

#if VLIGHT_X86_SIMD
namespace {
__attribute__((target("avx2,f16c"))) void half_to_float_f16c(const uint16_t* in, size_t n,
                                                             float* out) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8)
    _mm256_storeu_ps(out + i,
                     _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(in + i))));
  for (; i < n; ++i) out[i] = half_to_float(in[i]);
}
__attribute__((target("avx2,f16c"))) void float_to_half_f16c(const float* in, size_t n,
                                                             uint16_t* out) {
  size_t i = 0;
  for (; i + 8 <= n; i += 8)
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + i),
                     _mm256_cvtps_ph(_mm256_loadu_ps(in + i), _MM_FROUND_TO_NEAREST_INT));
  for (; i < n; ++i) out[i] = float_to_half(in[i]);
}
}  // namespace
#endif

void half_to_float(const uint16_t* in, size_t n, float* out) {
#if VLIGHT_X86_SIMD
  if (detail::have_avx2_fma_f16c()) return half_to_float_f16c(in, n, out);
#endif
  const float* table = detail::half_to_float_table();
  for (size_t i = 0; i < n; ++i) out[i] = table[in[i]];
}

void float_to_half(const float* in, size_t n, uint16_t* out) {
#if VLIGHT_X86_SIMD
  if (detail::have_avx2_fma_f16c()) return float_to_half_f16c(in, n, out);
#endif
  for (size_t i = 0; i < n; ++i) out[i] = float_to_half(in[i]);
}

HalfImage to_half(const Image& image) {
  HalfImage out;
  out.width = image.width;
  out.height = image.height;
  out.channels = image.channels;
  out.pixels.resize(image.pixels.size());
  for (size_t i = 0; i < image.pixels.size(); ++i) out.pixels[i] = float_to_half(image.pixels[i]);
  return out;
}

Image to_float(const HalfImage& image) {
  Image out(image.width, image.height, image.channels);
  for (size_t i = 0; i < image.pixels.size(); ++i) out.pixels[i] = half_to_float(image.pixels[i]);
  return out;
}

namespace {

// The file's bytes into *bytes (its memory reused), refusing a file over max_bytes.
Status read_file_bytes_into(const fs::path& file, uint64_t max_bytes, std::vector<char>* bytes) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return make_error(file.string(), "", "no such file");
  const uint64_t size = fs::file_size(file, ec);
  if (ec) return make_error(file.string(), "", "cannot be read: " + ec.message());
  if (size > max_bytes)
    return make_error(file.string(), "", "is " + std::to_string(size) + " bytes, over the limit");
  try {
    bytes->resize(size);
    std::ifstream in(file, std::ios::binary);
    if (!in.read(bytes->data(), std::streamsize(size)))
      return make_error(file.string(), "", "cannot be read");
    return {};
  } catch (const std::bad_alloc&) {
    return make_error(file.string(), "", "is " + std::to_string(size) + " bytes: out of memory");
  }
}

ImageHeader image_header(const detail::ForeignHeader& h) {
  ImageHeader out;
  out.width = h.width;
  out.height = h.height;
  out.channels = h.channels;
  out.format = h.format;
  out.exposure_time_s = h.exposure_time_s;
  out.f_number = h.f_number;
  out.iso = h.iso;
  return out;
}

// Decodes into *out (its memory reused when large enough).
template <class Out>
Status decode_exr_into(const std::string& name, const void* data, size_t size, int64_t max_pixels,
                       ExrType type, Out* out) {
  auto header = decode_exr_header(name, data, size);
  if (!header) return header.error();
  if (header->channels.size() > 16)
    return make_error(name, "",
                      "declared size " + std::to_string(header->width) + "x" +
                          std::to_string(header->height) + "x" +
                          std::to_string(header->channels.size()) + " is out of range");
  if (int64_t(header->width) * header->height > max_pixels)
    return make_error(name, "",
                      "declared size " + std::to_string(header->width) + "x" +
                          std::to_string(header->height) + " exceeds the limit of " +
                          std::to_string(max_pixels) + " pixels");
  out->width = header->width;
  out->height = header->height;
  out->channels = int(header->channels.size());
  out->pixels.resize(size_t(out->width) * out->height * out->channels);
  return decode_exr_pixels(name, data, size, *header, header->channels, type, out->pixels.data());
}

template <class Out>
Expected<Out> decode_exr_image(const std::string& name, const void* data, size_t size,
                               int64_t max_pixels, ExrType type) {
  Out out;
  if (Status s = decode_exr_into(name, data, size, max_pixels, type, &out); !s) return s.error();
  return out;
}

// An OpenEXR file's RGB(A)/Y/... channels (at most 16, as any image), read whole and decoded
// (its header parsed once). The read is bounded by what max_pixels allows stored raw (16
// channels of 4 bytes; a chunk that does not compress is kept raw) plus header and offsets, so
// a file padded with gigabytes is refused unread.
template <class Out>
Status read_exr_into(const fs::path& file, int64_t max_pixels, ExrType type, Out* out,
                     std::vector<char>* bytes) {
  const uint64_t raw = uint64_t(std::max<int64_t>(max_pixels, 0)) * 16 * 4;
  if (Status s = read_file_bytes_into(file, raw + raw / 8 + (uint64_t(64) << 20), bytes); !s)
    return s;
  return decode_exr_into(file.string(), bytes->data(), bytes->size(), max_pixels, type, out);
}

Expected<const detail::ForeignImageIO*> foreign(const fs::path& file) {
  auto io = detail::foreign_image_io();
  if (!io) return make_error(file.string(), "", io.message());
  return io;
}

}  // namespace

Expected<Image> decode_exr(const std::string& name, const void* data, size_t size,
                           int64_t max_pixels) {
  return decode_exr_image<Image>(name, data, size, max_pixels, ExrType::kFloat);
}

Expected<HalfImage> decode_exr_half(const std::string& name, const void* data, size_t size,
                                    int64_t max_pixels) {
  return decode_exr_image<HalfImage>(name, data, size, max_pixels, ExrType::kHalf);
}

Expected<ImageHeader> read_image_header(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return make_error(file.string(), "", "no such file");
  if (is_exr_file(file)) {
    auto h = read_exr_header(file);
    if (!h) return h.error();
    return to_image_header(*h);
  }
  auto io = foreign(file);
  if (!io) return io.error();
  detail::ForeignHeader h;
  if (std::string e = (*io)->read(file.string(), kMaxImagePixels, false, &h, nullptr, nullptr);
      !e.empty())
    return make_error(file.string(), "", e);
  return image_header(h);
}

namespace {

// read_image and read_half_image: OpenEXR by OpenEXR, anything else by the module; into *out,
// its memory (and *bytes', an EXR's) reused.
template <class Out>
Status read_any(const fs::path& file, int64_t max_pixels, Out* out, std::vector<char>* bytes) {
  constexpr bool half = std::is_same_v<Out, HalfImage>;
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return make_error(file.string(), "", "no such file");
  if (is_exr_file(file))
    return read_exr_into(file, max_pixels, half ? ExrType::kHalf : ExrType::kFloat, out, bytes);
  auto io = foreign(file);
  if (!io) return io.error();
  detail::ForeignHeader h;
  std::vector<float>* floats = nullptr;
  std::vector<uint16_t>* halves = nullptr;
  if constexpr (half)
    halves = &out->pixels;
  else
    floats = &out->pixels;
  if (std::string e = (*io)->read(file.string(), max_pixels, half, &h, floats, halves); !e.empty())
    return make_error(file.string(), "", e);
  out->width = h.width, out->height = h.height, out->channels = h.channels;
  return {};
}

template <class Out>
Expected<Out> read_any(const fs::path& file, int64_t max_pixels) {
  Out out;
  std::vector<char> bytes;
  if (Status s = read_any(file, max_pixels, &out, &bytes); !s) return s.error();
  return out;
}

}  // namespace

Expected<Image> read_image(const fs::path& file, int64_t max_pixels) {
  return read_any<Image>(file, max_pixels);
}

Expected<HalfImage> read_half_image(const fs::path& file, int64_t max_pixels) {
  return read_any<HalfImage>(file, max_pixels);
}

Status read_image_into(const fs::path& file, int64_t max_pixels, Image* out,
                       std::vector<char>* file_bytes) {
  return read_any(file, max_pixels, out, file_bytes);
}

Status write_exr(const fs::path& file, const Image& image, ExrPixelType type, bool sync) {
  if (image.pixels.size() != size_t(image.width) * image.height * image.channels)
    return make_error(file.string(), "", "image buffer does not match its size");
  if (image.width <= 0 || image.height <= 0 || image.channels <= 0)
    return make_error(file.string(), "", "empty image");
  // Never an infinity or NaN in a file: half floats end at 65504 (render --intensity 1e6 would
  // overflow them), so values beyond the pixel type's range are clamped to it; NaN (none should
  // reach here) is written as 0.
  const float limit = type == ExrPixelType::kHalf ? 65504.0f : std::numeric_limits<float>::max();
  const float* data = image.pixels.data();
  std::vector<float> clamped;
  auto outside = [&](float v) { return !(std::abs(v) <= limit); };
  if (std::any_of(image.pixels.begin(), image.pixels.end(), outside)) {
    clamped = image.pixels;
    for (float& v : clamped) v = std::isnan(v) ? 0.0f : std::clamp(v, -limit, limit);
    data = clamped.data();
  }
  return write_exr_channels(
      file, image.width, image.height, default_channel_names(image.channels), ExrType::kFloat, data,
      type == ExrPixelType::kHalf ? ExrType::kHalf : ExrType::kFloat, {}, sync);
}

Status write_png8(const fs::path& file, int width, int height, int channels,
                  const std::vector<uint8_t>& data) {
  if (width <= 0 || height <= 0 || !(channels == 1 || channels == 3 || channels == 4))
    return make_error(file.string(), "", "empty image");
  if (data.size() != size_t(width) * height * channels)
    return make_error(file.string(), "", "image buffer does not match its size");
  // Encoded by libpng into memory, then written with every write checked (write_bytes_atomic).
  // zlib level 3 with the Sub filter: rti-icon's 402x395 frame in 0.05 s whole-process against
  // 0.08 s at libpng's default (level 6, adaptive filters), for 10 % more bytes (180 KB against
  // 163 KB); render writes one per frame.
  std::vector<uint8_t> encoded;
  std::string error;
  png_structp png = png_create_write_struct(
      PNG_LIBPNG_VER_STRING, &error,
      [](png_structp p, png_const_charp m) {
        *static_cast<std::string*>(png_get_error_ptr(p)) = m;
        png_longjmp(p, 1);
      },
      [](png_structp, png_const_charp) {});
  png_infop info = png ? png_create_info_struct(png) : nullptr;
  if (!png || !info) {
    png_destroy_write_struct(&png, nullptr);
    return make_error(file.string(), "", "cannot be encoded: out of memory");
  }
  std::vector<png_const_bytep> rows(static_cast<size_t>(height));
  for (int y = 0; y < height; ++y) rows[size_t(y)] = data.data() + size_t(y) * width * channels;
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    return make_error(file.string(), "", "cannot be encoded: " + error);
  }
  png_set_write_fn(
      png, &encoded,
      [](png_structp p, png_bytep bytes, png_size_t n) {
        auto* out = static_cast<std::vector<uint8_t>*>(png_get_io_ptr(p));
        try {  // no C++ exception through libpng's C frames
          out->insert(out->end(), bytes, bytes + n);
        } catch (const std::bad_alloc&) {
          png_error(p, "out of memory");
        }
      },
      [](png_structp) {});  // memory: nothing to flush (null would fflush the vector)
  png_set_compression_level(png, 3);
  png_set_filter(png, 0, PNG_FILTER_SUB);
  png_set_IHDR(png, info, png_uint_32(width), png_uint_32(height), 8,
               channels == 1   ? PNG_COLOR_TYPE_GRAY
               : channels == 3 ? PNG_COLOR_TYPE_RGB
                               : PNG_COLOR_TYPE_RGBA,
               PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  png_write_rows(png, const_cast<png_bytepp>(rows.data()), png_uint_32(height));
  png_write_end(png, info);
  png_destroy_write_struct(&png, &info);
  return write_bytes_atomic(file, encoded.data(), encoded.size(), false);
}

Status write_png_display(const fs::path& file, const Image& display_encoded) {
  std::vector<uint8_t> bytes(display_encoded.pixels.size());
  for (size_t i = 0; i < bytes.size(); ++i) {
    float v = display_encoded.pixels[i];
    v = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
    bytes[i] = uint8_t(std::lround(v * 255.0f));
  }
  return write_png8(file, display_encoded.width, display_encoded.height, display_encoded.channels,
                    bytes);
}

namespace {

// Per output index along one axis: the input indices it covers and their shares (the overlap of
// the output pixel's footprint with each input pixel, summing to 1).
struct Taps {
  std::vector<int> first, count;
  std::vector<float> weight;  // count[o] weights from offset[o]
  std::vector<size_t> offset;
};
Taps box_taps(int in, int out) {
  Taps t;
  const double scale = double(in) / out;
  for (int o = 0; o < out; ++o) {
    // Upscaling: a footprint of one input pixel centred on the output pixel's centre.
    const double c = (o + 0.5) * scale, half = std::max(scale, 1.0) / 2;
    const double a = std::max(0.0, c - half), b = std::min(double(in), c + half);
    const int i0 = std::min(in - 1, int(a)), i1 = std::max(i0 + 1, std::min(in, int(std::ceil(b))));
    t.first.push_back(i0);
    t.count.push_back(i1 - i0);
    t.offset.push_back(t.weight.size());
    double sum = 0;
    for (int i = i0; i < i1; ++i)
      sum += std::max(0.0, std::min(b, i + 1.0) - std::max(a, double(i)));
    for (int i = i0; i < i1; ++i) {
      const double w = std::max(0.0, std::min(b, i + 1.0) - std::max(a, double(i)));
      t.weight.push_back(float(sum > 0 ? w / sum : 1.0 / (i1 - i0)));
    }
  }
  return t;
}

}  // namespace

Image resize(const Image& image, int width, int height) {
  const int c = image.channels;
  if (image.width <= 0 || image.height <= 0 || width <= 0 || height <= 0)
    return Image(std::max(width, 0), std::max(height, 0), c);
  const Taps tx = box_taps(image.width, width), ty = box_taps(image.height, height);
  Image across(width, image.height, c);  // rows resized first, then columns
  for (int y = 0; y < image.height; ++y)
    for (int x = 0; x < width; ++x)
      for (int k = 0; k < c; ++k) {
        float v = 0;
        for (int j = 0; j < tx.count[size_t(x)]; ++j)
          v +=
              tx.weight[tx.offset[size_t(x)] + size_t(j)] * image.at(tx.first[size_t(x)] + j, y, k);
        across.at(x, y, k) = v;
      }
  Image out(width, height, c);
  for (int y = 0; y < height; ++y)
    for (int j = 0; j < ty.count[size_t(y)]; ++j) {
      const float w = ty.weight[ty.offset[size_t(y)] + size_t(j)];
      const float* src = across.row(ty.first[size_t(y)] + j);
      float* dst = out.row(y);
      for (size_t i = 0; i < size_t(width) * c; ++i) dst[i] += w * src[i];
    }
  return out;
}

Image tile_images(const std::vector<Image>& thumbs, int columns, int gap, float background) {
  if (thumbs.empty()) return {};
  const int tw = thumbs[0].width, th = thumbs[0].height, c = thumbs[0].channels;
  columns = std::max(1, std::min(columns, int(thumbs.size())));
  const int rows = (int(thumbs.size()) + columns - 1) / columns;
  Image sheet(gap + columns * (tw + gap), gap + rows * (th + gap), c, background);
  for (size_t i = 0; i < thumbs.size(); ++i) {
    const Image& t = thumbs[i];
    const int x0 = gap + int(i % columns) * (tw + gap), y0 = gap + int(i / columns) * (th + gap);
    for (int y = 0; y < std::min(th, t.height); ++y)
      std::copy(t.row(y), t.row(y) + size_t(std::min(tw, t.width)) * c,
                sheet.row(y0 + y) + size_t(x0) * c);
  }
  return sheet;
}

// binary16 -> float for the portable kernels: a 256 KiB table built once.
const float* detail::half_to_float_table() {
  static const std::vector<float> table = [] {
    std::vector<float> v(65536);
    for (uint32_t h = 0; h < 65536; ++h) v[h] = half_to_float(uint16_t(h));
    return v;
  }();
  return table.data();
}

}  // namespace vlight::lightfield
