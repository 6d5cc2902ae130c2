// Header-only conversions between vlight's Image (interleaved float, RGB order) and cv::Mat.
// Include it only where OpenCV is wanted; the libraries never expose OpenCV types.
#pragma once

#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include "vlight/lightfield/image.h"

namespace vlight::interop {

// To a CV_32FC(channels) matrix (a copy). With `bgr`, RGB(A) is reordered to OpenCV's BGR(A).
inline cv::Mat to_mat(const lightfield::Image& image, bool bgr = false) {
  cv::Mat m(image.height, image.width, CV_32FC(image.channels));
  for (int y = 0; y < image.height; ++y)
    std::copy(image.row(y), image.row(y) + size_t(image.width) * image.channels, m.ptr<float>(y));
  if (bgr && image.channels == 3) cv::cvtColor(m, m, cv::COLOR_RGB2BGR);
  if (bgr && image.channels == 4) cv::cvtColor(m, m, cv::COLOR_RGBA2BGRA);
  return m;
}

// From any depth (8-bit and 16-bit unsigned are scaled to [0, 1]) and 1 to 4 channels (a copy).
// With `bgr`, OpenCV's BGR(A) order becomes RGB(A).
inline lightfield::Image from_mat(const cv::Mat& mat, bool bgr = false) {
  cv::Mat f;
  const double scale = mat.depth() == CV_8U    ? 1.0 / 255.0
                       : mat.depth() == CV_16U ? 1.0 / 65535.0
                                               : 1.0;
  mat.convertTo(f, CV_MAKETYPE(CV_32F, mat.channels()), scale);
  if (bgr && f.channels() == 3) cv::cvtColor(f, f, cv::COLOR_BGR2RGB);
  if (bgr && f.channels() == 4) cv::cvtColor(f, f, cv::COLOR_BGRA2RGBA);
  lightfield::Image out(f.cols, f.rows, f.channels());
  for (int y = 0; y < f.rows; ++y)
    std::copy(f.ptr<float>(y), f.ptr<float>(y) + size_t(f.cols) * f.channels(), out.row(y));
  return out;
}

}  // namespace vlight::interop
