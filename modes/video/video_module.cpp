// libvlight-video.so: filmed frames from a video file or a camera device through OpenCV's
// VideoCapture (video_io.h), loaded by FrameSource on first use.
#include <opencv2/core/utils/logger.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include "video_io.h"

namespace vlight::modes::detail {
namespace {

void* open(const std::string& file, int device, std::string* error) {
  // OpenCV's backends log their own attempts on stderr: vlight's one-line error says what failed.
  cv::utils::logging::setLogLevel(cv::utils::logging::LOG_LEVEL_SILENT);
  auto capture = std::make_unique<cv::VideoCapture>();
  try {
    if (device >= 0)
      capture->open(device);
    else
      capture->open(file);
  } catch (const cv::Exception& e) {
    *error = e.what();
    return nullptr;
  }
  if (!capture->isOpened()) return nullptr;
  return capture.release();
}

int read(void* handle, std::vector<float>* rgb_out, int* width, int* height, std::string* error) {
  auto* capture = static_cast<cv::VideoCapture*>(handle);
  cv::Mat bgr;
  try {
    if (!capture->read(bgr) || bgr.empty()) return 0;
    cv::Mat rgb;
    if (bgr.channels() == 1)
      cv::cvtColor(bgr, rgb, cv::COLOR_GRAY2RGB);
    else
      cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
    cv::Mat f;
    rgb.convertTo(f, CV_32FC3, bgr.depth() == CV_16U ? 1.0 / 65535 : 1.0 / 255);
    *width = f.cols;
    *height = f.rows;
    rgb_out->resize(size_t(f.cols) * f.rows * 3);
    for (int y = 0; y < f.rows; ++y)
      std::copy_n(f.ptr<float>(y), size_t(f.cols) * 3, rgb_out->data() + size_t(y) * f.cols * 3);
    return 1;
  } catch (const cv::Exception& e) {
    *error = e.what();
    return -1;
  }
}

void close(void* handle) { delete static_cast<cv::VideoCapture*>(handle); }

const VideoIO kModule{kVideoIOVersion, open, read, close};

}  // namespace
}  // namespace vlight::modes::detail

extern "C" __attribute__((visibility("default"))) const vlight::modes::detail::VideoIO*
vlight_video_io() {
  return &vlight::modes::detail::kModule;
}
