// libvlight-oiio.so: the images vlight reads in formats other than OpenEXR, through
// OpenImageIO (detail/foreign_images.h). Loaded by lightfield's image.h on first use.
#include <OpenImageIO/imageio.h>

#include <filesystem>
#include <string>

#include "jpeg_check.h"
#include "vlight/lightfield/detail/foreign_images.h"
#include "vlight/lightfield/limits.h"

namespace vlight::lightfield::detail {
namespace {

std::string oiio_error(const std::unique_ptr<OIIO::ImageInput>& in) {
  std::string e = in ? in->geterror() : OIIO::geterror();
  if (e.empty()) e = OIIO::geterror();
  e = e.substr(0, e.find('\n'));
  return e.empty() ? "cannot be read" : e;
}

std::string read(const std::string& file, int64_t max_pixels, bool half, ForeignHeader* header,
                 std::vector<float>* floats, std::vector<uint16_t>* halves) {
  auto in = OIIO::ImageInput::open(file);
  if (!in) return "cannot be read: " + oiio_error(in);
  const OIIO::ImageSpec& spec = in->spec();
  if (spec.width <= 0 || spec.height <= 0 || spec.width > kMaxImageDimension ||
      spec.height > kMaxImageDimension || spec.nchannels <= 0 || spec.nchannels > 16)
    return "declared size " + std::to_string(spec.width) + "x" + std::to_string(spec.height) + "x" +
           std::to_string(spec.nchannels) + " is out of range";
  if (int64_t(spec.width) * spec.height > max_pixels)
    return "declared size " + std::to_string(spec.width) + "x" + std::to_string(spec.height) +
           " exceeds the limit of " + std::to_string(max_pixels) + " pixels";
  header->width = spec.width;
  header->height = spec.height;
  header->channels = spec.nchannels;
  header->format = in->format_name();
  header->exposure_time_s = spec.get_float_attribute("ExposureTime", 0.0f);
  header->f_number = spec.get_float_attribute("FNumber", 0.0f);
  header->iso = spec.get_int_attribute("Exif:PhotographicSensitivity",
                                       spec.get_int_attribute("Exif:ISOSpeedRatings", 0));
  if (!floats && !halves) return "";
  const size_t n = size_t(spec.width) * spec.height * spec.nchannels;
  bool ok;
  if (half) {
    halves->resize(n);
    ok = in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::HALF, halves->data());
  } else {
    floats->resize(n);
    ok = in->read_image(0, 0, 0, spec.nchannels, OIIO::TypeDesc::FLOAT, floats->data());
  }
  if (!ok) return "cannot be decoded: " + oiio_error(in);
  in->close();
  // OIIO's JPEG reader decodes a truncated or scrambled file without a word (jpeg_check.h).
  if (header->format == "jpeg")
    if (Status s = check_jpeg_data(file); !s) {
      const std::string& m = s.message();  // "FILE: what": the caller names the file
      return m.rfind(file + ": ", 0) == 0 ? m.substr(file.size() + 2) : m;
    }
  return "";
}

const ForeignImageIO kModule{kForeignImageIOVersion, read};

}  // namespace
}  // namespace vlight::lightfield::detail

extern "C" __attribute__((visibility("default"))) const vlight::lightfield::detail::ForeignImageIO*
vlight_foreign_image_io() {
  return &vlight::lightfield::detail::kModule;
}
