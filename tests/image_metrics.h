// Image comparison for tests: PSNR on display-referred 8-bit sRGB (what a viewer sees) and on
// scene-linear values.
#pragma once

#include <cmath>
#include <limits>
#include <vector>

#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/display.h"
#include "vlight/lightfield/image.h"

namespace vlight::test {

inline double psnr_from_mse(double mse, double peak) {
  return mse <= 0 ? std::numeric_limits<double>::infinity() : 10.0 * std::log10(peak * peak / mse);
}

// PSNR of two scene-linear images after the display transform and 8-bit quantisation.
inline double psnr_srgb8(const lightfield::Image& a, const lightfield::Image& b) {
  static const auto display = lightfield::DisplayTransform::create();
  std::vector<uint8_t> x, y;
  display->to_srgb8(a, &x);
  display->to_srgb8(b, &y);
  double se = 0;
  for (size_t i = 0; i < x.size(); ++i) se += (double(x[i]) - y[i]) * (double(x[i]) - y[i]);
  return psnr_from_mse(se / double(x.size()), 255.0);
}

// PSNR of scene-linear values with peak 1.
inline double psnr_linear(const lightfield::Image& a, const lightfield::Image& b) {
  double se = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i) {
    double d = double(a.pixels[i]) - b.pixels[i];
    se += d * d;
  }
  return psnr_from_mse(se / double(a.pixels.size()), 1.0);
}

}  // namespace vlight::test
