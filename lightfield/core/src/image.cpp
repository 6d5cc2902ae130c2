#include "vlight/lightfield/image.h"

#include <Imath/half.h>
#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imagebuf.h>
#include <OpenImageIO/imagebufalgo.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "jpeg_check.h"
#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/file_io.h"

namespace vlight::lightfield {
namespace fs = std::filesystem;

float half_to_float(uint16_t h) {
  Imath::half v;
  v.setBits(h);
  return float(v);
}

uint16_t float_to_half(float f) { return Imath::half(f).bits(); }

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

std::string oiio_error(const std::unique_ptr<OIIO::ImageInput>& in) {
  std::string e = in ? in->geterror() : OIIO::geterror();
  if (e.empty()) e = OIIO::geterror();
  auto nl = e.find('\n');
  if (nl != std::string::npos) e.resize(nl);
  return e.empty() ? "cannot be read" : e;
}

Expected<std::unique_ptr<OIIO::ImageInput>> open_checked(const fs::path& file, int64_t max_pixels,
                                                         ImageHeader* header) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return make_error(file.string(), "", "no such file");
  auto in = OIIO::ImageInput::open(file.string());
  if (!in) return make_error(file.string(), "", "cannot be read: " + oiio_error(in));
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.width > kMaxImageDimension ||
      spec.height > kMaxImageDimension || spec.nchannels <= 0 || spec.nchannels > 16) {
    return make_error(file.string(), "",
                      "declared size " + std::to_string(spec.width) + "x" +
                          std::to_string(spec.height) + "x" + std::to_string(spec.nchannels) +
                          " is out of range");
  }
  if (int64_t(spec.width) * spec.height > max_pixels) {
    return make_error(file.string(), "",
                      "declared size " + std::to_string(spec.width) + "x" +
                          std::to_string(spec.height) + " exceeds the limit of " +
                          std::to_string(max_pixels) + " pixels");
  }
  if (header) {
    header->width = spec.width;
    header->height = spec.height;
    header->channels = spec.nchannels;
    header->format = in->format_name();
    header->exposure_time_s = spec.get_float_attribute("ExposureTime", 0.0f);
    header->f_number = spec.get_float_attribute("FNumber", 0.0f);
    header->iso = spec.get_int_attribute("Exif:PhotographicSensitivity",
                                         spec.get_int_attribute("Exif:ISOSpeedRatings", 0));
  }
  return in;
}

}  // namespace

Expected<ImageHeader> read_image_header(const fs::path& file) {
  ImageHeader header;
  auto in = open_checked(file, kMaxImagePixels, &header);
  if (!in) return in.error();
  (*in)->close();
  return header;
}

template <class Out, class T>
static Expected<Out> read_as(const fs::path& file, int64_t max_pixels, OIIO::TypeDesc type) {
  ImageHeader header;
  auto in = open_checked(file, max_pixels, &header);
  if (!in) return in.error();
  Out out;
  out.width = header.width;
  out.height = header.height;
  out.channels = header.channels;
  out.pixels.resize(size_t(header.width) * header.height * header.channels);
  bool ok = (*in)->read_image(0, 0, 0, header.channels, type, out.pixels.data());
  if (!ok) return make_error(file.string(), "", "cannot be decoded: " + oiio_error(*in));
  (*in)->close();
  // OIIO's JPEG reader decodes a truncated or scrambled file without a word (jpeg_check.h).
  if (header.format == "jpeg")
    if (Status s = check_jpeg_data(file); !s) return s.error();
  return out;
}

Expected<Image> read_image(const fs::path& file, int64_t max_pixels) {
  return read_as<Image, float>(file, max_pixels, OIIO::TypeDesc::FLOAT);
}

Expected<HalfImage> read_half_image(const fs::path& file, int64_t max_pixels) {
  return read_as<HalfImage, uint16_t>(file, max_pixels, OIIO::TypeDesc::HALF);
}

namespace {

// Encodes through OIIO into memory, then writes the bytes with every write checked
// (write_bytes_atomic): OIIO's writers do not all report a failed write (a full disk left a
// 0-byte PNG in place of a good one), so the file system is only touched by our own calls.
Status write_oiio(const fs::path& file, const char* format, int w, int h, int c,
                  OIIO::TypeDesc file_type, OIIO::TypeDesc data_type, const void* data, bool sync) {
  if (w <= 0 || h <= 0 || c <= 0) return make_error(file.string(), "", "empty image");
  // The buffer and its proxy outlive the writer (declared first): its destructor may still close
  // through the proxy.
  std::vector<unsigned char> encoded;
  OIIO::Filesystem::IOVecOutput memory(encoded);
  auto out = OIIO::ImageOutput::create(format);
  if (!out) return make_error(file.string(), "", std::string("no ") + format + " writer");
  if (!out->supports("ioproxy") || !out->set_ioproxy(&memory))
    return make_error(file.string(), "",
                      std::string("the ") + format + " writer cannot encode to memory");
  OIIO::ImageSpec spec(w, h, c, file_type);
  if (std::strcmp(format, "openexr") == 0) spec.attribute("compression", "zip");
  // No time stamp in the file: identical pixels give identical bytes (and checksums), so a
  // resumed ingest or a re-run capture reproduces its package exactly.
  spec.attribute("DateTime", "");
  if (!out->open(file.string(), spec)) {
    std::string e = out->geterror();
    return make_error(file.string(), "", "cannot be encoded: " + e.substr(0, e.find('\n')));
  }
  bool ok = out->write_image(data_type, data);
  ok = out->close() && ok;
  if (!ok || encoded.empty()) {
    std::string e = out->geterror();
    return make_error(file.string(), "", "cannot be encoded: " + e.substr(0, e.find('\n')));
  }
  return write_bytes_atomic(file, encoded.data(), encoded.size(), sync);
}

}  // namespace

Status write_exr(const fs::path& file, const Image& image, ExrPixelType type, bool sync) {
  if (image.pixels.size() != size_t(image.width) * image.height * image.channels)
    return make_error(file.string(), "", "image buffer does not match its size");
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
  return write_oiio(file, "openexr", image.width, image.height, image.channels,
                    type == ExrPixelType::kHalf ? OIIO::TypeDesc::HALF : OIIO::TypeDesc::FLOAT,
                    OIIO::TypeDesc::FLOAT, data, sync);
}

Status write_png8(const fs::path& file, int width, int height, int channels,
                  const std::vector<uint8_t>& data) {
  if (data.size() != size_t(width) * height * channels)
    return make_error(file.string(), "", "image buffer does not match its size");
  return write_oiio(file, "png", width, height, channels, OIIO::TypeDesc::UINT8,
                    OIIO::TypeDesc::UINT8, data.data(), false);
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

Image resize(const Image& image, int width, int height) {
  OIIO::ImageSpec in_spec(image.width, image.height, image.channels, OIIO::TypeDesc::FLOAT);
  OIIO::ImageBuf src(in_spec, const_cast<float*>(image.pixels.data()));
  OIIO::ImageSpec out_spec(width, height, image.channels, OIIO::TypeDesc::FLOAT);
  OIIO::ImageBuf dst(out_spec);
  OIIO::ImageBufAlgo::resize(dst, src, "box");
  Image out(width, height, image.channels);
  dst.get_pixels(OIIO::ROI::All(), OIIO::TypeDesc::FLOAT, out.pixels.data());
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
