// Filmed frames for RV non-rigid: a folder of images (lightfield's read_image), or a video file
// or camera device through OpenCV's VideoCapture in the video module (video_io.h).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <filesystem>

#include "video_io.h"
#include "vlight/lightfield/detail/modules.h"
#include "vlight/lightfield/image.h"
#include "vlight/modes/modes.h"

namespace vlight::modes {
namespace fs = std::filesystem;
namespace lf = vlight::lightfield;

struct FrameSource::Impl {
  std::string spec;
  int width = 0, height = 0;
  std::vector<fs::path> files;  // a folder's frames
  size_t next_file = 0;
  const detail::VideoIO* video = nullptr;  // a video file or a device: the module
  void* capture = nullptr;                 // and its open capture
  bool device = false;
  int64_t frame_no = 0;
  Impl() = default;
  Impl(const Impl&) = delete;  // owns the capture
  Impl& operator=(const Impl&) = delete;
  ~Impl() {
    if (capture) video->close(capture);
  }
};

namespace {

Expected<const detail::VideoIO*> video_io(const std::string& spec) {
  auto f = lf::detail::module_function("libvlight-video.so", "vlight_video_io");
  if (!f) return Error{spec + ": video and cameras need OpenCV's videoio: " + f.message()};
  using Entry = const detail::VideoIO* (*)();
  const detail::VideoIO* io = reinterpret_cast<Entry>(*f)();
  if (!io || io->version != detail::kVideoIOVersion)
    return Error{spec + ": libvlight-video.so is not this build's module (rebuild vlight)"};
  return io;
}

}  // namespace

FrameSource::FrameSource(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
FrameSource::FrameSource(FrameSource&&) noexcept = default;
FrameSource& FrameSource::operator=(FrameSource&&) noexcept = default;
FrameSource::~FrameSource() = default;

Expected<FrameSource> FrameSource::open(const std::string& spec, int width, int height) {
  auto impl = std::make_unique<Impl>();
  impl->spec = spec;
  impl->width = width;
  impl->height = height;
  std::error_code ec;
  if (fs::is_directory(spec, ec)) {
    static const char* kExt[] = {".png", ".jpg", ".jpeg", ".exr", ".tif", ".tiff", ".bmp"};
    for (const auto& e : fs::directory_iterator(spec, ec)) {
      std::string ext = e.path().extension().string();
      std::transform(ext.begin(), ext.end(), ext.begin(),
                     [](unsigned char c) { return char(std::tolower(c)); });
      if (e.is_regular_file(ec) &&
          std::find(std::begin(kExt), std::end(kExt), ext) != std::end(kExt))
        impl->files.push_back(e.path());
    }
    if (impl->files.empty()) return Error{spec + ": no frames (png, jpg, exr, tif or bmp files)"};
    std::sort(impl->files.begin(), impl->files.end());
    return FrameSource(std::move(impl));
  }
  const bool digits =
      !spec.empty() && spec.size() < 4 && std::all_of(spec.begin(), spec.end(), [](char c) {
        return std::isdigit(static_cast<unsigned char>(c));
      });
  if (!digits && !fs::is_regular_file(spec, ec))
    return Error{spec + ": no such folder, video file or camera device"};
  auto io = video_io(spec);
  if (!io) return io.error();
  impl->video = *io;
  impl->device = digits;
  std::string error;
  impl->capture = impl->video->open(spec, digits ? std::stoi(spec) : -1, &error);
  if (!error.empty()) return Error{spec + ": cannot be opened: " + error};
  if (!impl->capture)
    return Error{spec +
                 (digits ? ": camera device cannot be opened" : ": not a video OpenCV can read")};
  return FrameSource(std::move(impl));
}

int FrameSource::count() const { return impl_->capture ? -1 : int(impl_->files.size()); }

Expected<bool> FrameSource::next(lf::Image* frame) {
  Impl& im = *impl_;
  const std::string name =
      im.files.empty() ? im.spec + ": frame " + std::to_string(im.frame_no)
                       : (im.next_file < im.files.size() ? im.files[im.next_file].string() : "");
  if (!im.files.empty()) {
    if (im.next_file >= im.files.size()) return false;
    auto img = lf::read_image(im.files[im.next_file++]);
    if (!img) return img.error();
    if (img->channels < 3) {  // grey: replicate
      lf::Image rgb(img->width, img->height, 3);
      for (size_t p = 0; p < size_t(img->width) * img->height; ++p)
        for (int c = 0; c < 3; ++c) rgb.pixels[3 * p + c] = img->pixels[p * img->channels];
      *img = std::move(rgb);
    } else if (img->channels > 3) {
      lf::Image rgb(img->width, img->height, 3);
      for (size_t p = 0; p < size_t(img->width) * img->height; ++p)
        for (int c = 0; c < 3; ++c) rgb.pixels[3 * p + c] = img->pixels[p * img->channels + c];
      *img = std::move(rgb);
    }
    *frame = std::move(*img);
  } else {
    std::string error;
    int w = 0, h = 0;
    std::vector<float> rgb;
    const int got = im.video->read(im.capture, &rgb, &w, &h, &error);
    if (got < 0) return Error{name + ": " + error};
    if (got == 0) {
      if (im.device) return Error{name + ": the camera stopped delivering frames"};
      return false;
    }
    *frame = lf::Image(w, h, 3);
    frame->pixels = std::move(rgb);
    ++im.frame_no;
  }
  if (frame->width != im.width || frame->height != im.height)
    return Error{name + ": is " + std::to_string(frame->width) + "x" +
                 std::to_string(frame->height) + ", the light camera's intrinsics say " +
                 std::to_string(im.width) + "x" + std::to_string(im.height)};
  for (float& v : frame->pixels) v = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
  return true;
}

}  // namespace vlight::modes
