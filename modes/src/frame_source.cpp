// Filmed frames for RV non-rigid: a folder of images through OpenImageIO, or a video file or
// camera device through OpenCV's VideoCapture.
#include <algorithm>
#include <cctype>
#include <filesystem>
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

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
  cv::VideoCapture capture;  // a video file or a device
  bool device = false;
  int64_t frame_no = 0;
};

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
  // OpenCV's backends log their own attempts on stderr: our one-line error says what failed.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  try {
    if (digits) {
      impl->device = true;
      impl->capture.open(std::stoi(spec));
    } else if (fs::is_regular_file(spec, ec)) {
      impl->capture.open(spec);
    } else {
      return Error{spec + ": no such folder, video file or camera device"};
    }
  } catch (const cv::Exception& e) {
    return Error{spec + ": cannot be opened: " + e.what()};
  }
  if (!impl->capture.isOpened())
    return Error{spec +
                 (digits ? ": camera device cannot be opened" : ": not a video OpenCV can read")};
  return FrameSource(std::move(impl));
}

int FrameSource::count() const { return impl_->capture.isOpened() ? -1 : int(impl_->files.size()); }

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
    cv::Mat bgr;
    try {
      if (!im.capture.read(bgr) || bgr.empty()) {
        if (im.device) return Error{name + ": the camera stopped delivering frames"};
        return false;
      }
    } catch (const cv::Exception& e) {
      return Error{name + ": " + e.what()};
    }
    cv::Mat rgb;
    if (bgr.channels() == 1)
      cv::cvtColor(bgr, rgb, cv::COLOR_GRAY2RGB);
    else
      cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    cv::Mat f;
    rgb.convertTo(f, CV_32FC3, bgr.depth() == CV_16U ? 1.0 / 65535 : 1.0 / 255);
    *frame = lf::Image(f.cols, f.rows, 3);
    for (int y = 0; y < f.rows; ++y)
      std::copy_n(f.ptr<float>(y), size_t(f.cols) * 3, frame->row(y));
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
