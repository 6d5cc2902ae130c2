// Image quality metrics (metrics.h): PSNR on 8-bit sRGB and scene-linear values, SSIM of
// luminance, and the frame-to-frame change of the stability measure.
#include "vlight/eval/metrics.h"

#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <string>
#include <vector>

#include "vlight/lightfield/reflectance_model.h"

namespace vlight::eval {
namespace {

using lightfield::Image;

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---- 8-bit sRGB codes -------------------------------------------------------------------------

// The documented code of one value (metrics.h), by the formula.
int srgb8_by_formula(float x) {
  if (!std::isfinite(x) || !(x > 0.0f)) return 0;
  const double e = lightfield::srgb_encode(std::min(x, 1.0f));
  return std::clamp(int(std::floor(e * 255.0 + 0.5)), 0, 255);
}

// The same code through a table: x in [0, 1) falls in bucket floor(x * kBuckets) (exact: a power
// of two scale), whose lowest value's code is `base`; the code rises at exact thresholds (the
// smallest float whose code is k). The slope d(code)/dx is at most 12.92 * 255 < kBuckets, so a
// bucket holds at most one threshold (checked when the table is built) and one comparison ends.
class Srgb8Table {
 public:
  static constexpr int kBuckets = 16384;

  Srgb8Table() {
    const uint32_t one = std::bit_cast<uint32_t>(1.0f);
    threshold_[0] = 0.0f;
    for (int k = 1; k <= 255; ++k) {
      // Positive floats order as their bit patterns: bisect for the first with code >= k.
      uint32_t lo = 0, hi = one;  // code(lo) < k <= code(hi)
      while (hi - lo > 1) {
        const uint32_t mid = lo + (hi - lo) / 2;
        (srgb8_by_formula(std::bit_cast<float>(mid)) >= k ? hi : lo) = mid;
      }
      threshold_[k] = std::bit_cast<float>(hi);
    }
    threshold_[256] = std::numeric_limits<float>::infinity();  // never reached from below 1
    for (int i = 0; i < kBuckets; ++i) {
      base_[i] = uint8_t(srgb8_by_formula(float(i) / kBuckets));
      // The bucket's last float must be at most one step above its base.
      const float last = std::nextafter(float(i + 1) / kBuckets, 0.0f);
      assert(srgb8_by_formula(last) <= base_[i] + 1);
      (void)last;
    }
    base_[kBuckets] = 255;
  }

  // Branch-free (HDR highlights and NaN would defeat branch prediction).
  uint8_t operator()(float x) const {
    // On the bit pattern: negative values (sign bit), infinities and NaN are all >= +inf's.
    uint32_t bits = std::bit_cast<uint32_t>(x);
    bits = bits < 0x7F800000u ? bits : 0u;  // -> 0
    bits = std::min(bits, 0x3F800000u);     // >= 1 -> 1
    x = std::bit_cast<float>(bits);
    const int code = base_[int(x * float(kBuckets))];  // x = 1: the last entry, 255
    return uint8_t(code + int(x >= threshold_[code + 1]));
  }

 private:
  std::array<float, 257> threshold_{};
  std::array<uint8_t, kBuckets + 1> base_{};
};

const Srgb8Table& srgb8_table() {
  static const Srgb8Table table;
  return table;
}

int colour_channels(const Image& image) { return image.channels >= 3 ? 3 : 1; }

// ---- deterministic reductions -----------------------------------------------------------------

// Sum of f(begin, end) over fixed blocks of [0, n), added in block order: independent of threads.
template <class T, class F>
T block_sum(size_t n, size_t block, const F& f) {
  const size_t blocks = (n + block - 1) / block;
  std::vector<T> part(blocks, T{});
  tbb::parallel_for(size_t(0), blocks,
                    [&](size_t b) { part[b] = f(b * block, std::min(n, (b + 1) * block)); });
  T sum{};
  for (const T& v : part) sum += v;
  return sum;
}

double psnr_from_mse(double mse, double peak) {
  if (!(mse > 0.0)) return kIdenticalDb;
  return std::min(kIdenticalDb, 10.0 * std::log10(peak * peak / mse));
}

// ---- one pass over a pair ---------------------------------------------------------------------
//
// Everything is measured in one pass over row bands, without image-sized buffers: each row of the
// pair is converted to 8-bit codes once per band that needs it, summed (errors) and turned into
// luminance (SSIM).

enum Want : unsigned { kCodes = 1, kLinear = 2, kSsim = 4 };

struct Sums {
  uint64_t squared8 = 0, absolute8 = 0;  // over the colour values' codes: exact
  double squared_linear = 0;
  double ssim = 0;  // over the valid windows
  Sums& operator+=(const Sums& o) {
    squared8 += o.squared8;
    absolute8 += o.absolute8;
    squared_linear += o.squared_linear;
    ssim += o.ssim;
    return *this;
  }
};

float finite_or_zero(float v) { return std::isfinite(v) ? v : 0.0f; }

// Rec. 709 luminance weights times each 8-bit value.
const std::array<std::array<double, 256>, 3>& luminance_weights() {
  static const auto weights = [] {
    std::array<std::array<double, 256>, 3> w{};
    for (int v = 0; v < 256; ++v) {
      w[0][v] = 0.2126 * v;
      w[1][v] = 0.7152 * v;
      w[2][v] = 0.0722 * v;
    }
    return w;
  }();
  return weights;
}

// One row of the pair (NC colour channels of `stride`): when `count`, adds its errors to `sums`;
// when `ya`, writes the luminance of both rows' codes to ya and yb.
template <int NC>
void pair_row(const float* a, const float* b, int width, int stride, unsigned want, bool count,
              Sums& sums, double* ya, double* yb) {
  if (count && (want & kLinear)) {
    double squared = 0;
    for (int x = 0; x < width; ++x)
      for (int c = 0; c < NC; ++c) {
        const double d =
            double(finite_or_zero(a[x * stride + c])) - finite_or_zero(b[x * stride + c]);
        squared += d * d;
      }
    sums.squared_linear += squared;
  }
  const bool errors = count && (want & kCodes);
  if (!errors && !ya) return;
  const Srgb8Table& table = srgb8_table();
  const auto& w = luminance_weights();
  uint64_t squared = 0, absolute = 0;
  for (int x = 0; x < width; ++x) {
    int ca[NC], cb[NC];
    for (int c = 0; c < NC; ++c) {
      ca[c] = table(a[x * stride + c]);
      cb[c] = table(b[x * stride + c]);
      const int d = ca[c] - cb[c];
      squared += uint64_t(d * d);
      absolute += uint64_t(d < 0 ? -d : d);
    }
    if (ya) {
      if constexpr (NC == 3) {
        ya[x] = w[0][ca[0]] + w[1][ca[1]] + w[2][ca[2]];
        yb[x] = w[0][cb[0]] + w[1][cb[1]] + w[2][cb[2]];
      } else {
        ya[x] = double(ca[0]);
        yb[x] = double(cb[0]);
      }
    }
  }
  if (errors) {
    sums.squared8 += squared;
    sums.absolute8 += absolute;
  }
}

int ssim_window(int width, int height) {
  int w = std::min({kSsimWindow, width, height});
  if (w % 2 == 0) --w;
  return std::max(w, 1);
}

struct Measures {
  double psnr_srgb8_db = 0, psnr_linear_db = 0, ssim = 0, mean_abs_change_srgb8 = 0;
};

// The measures `want` asks for, of a pair that check_pair() accepts.
Measures measure(const Image& a, const Image& b, unsigned want) {
  const int width = a.width, height = a.height, nc = colour_channels(a), stride = a.channels;
  const auto row_pass = nc == 3 ? pair_row<3> : pair_row<1>;
  const size_t row_values = size_t(width) * stride;
  Sums sums;
  double windows = 1;

  if (!(want & kSsim)) {
    sums = block_sum<Sums>(size_t(height), 16, [&](size_t y0, size_t y1) {
      Sums s;
      for (size_t y = y0; y < y1; ++y)
        row_pass(a.pixels.data() + y * row_values, b.pixels.data() + y * row_values, width, stride,
                 want, true, s, nullptr, nullptr);
      return s;
    });
  } else {
    // SSIM: bands of output rows, each filtered by OpenCV over just the input rows its windows
    // cover; only the windows fully inside the image are kept, so the border mode never matters.
    // A band owns its first rows' errors (the last band all its rows), so each row counts once.
    // Four local means suffice: x, y, x^2 + y^2 (the variances appear only as their sum) and xy.
    // Every term is computed symmetrically in x and y, so SSIM(x, y) = SSIM(y, x); for x = y the
    // sums differ from the products only by exact doublings, so SSIM(x, x) = 1 with no rounding.
    constexpr double kC1 = (0.01 * 255) * (0.01 * 255);
    constexpr double kC2 = (0.03 * 255) * (0.03 * 255);
    constexpr int kBandRows = 32;
    const int win = ssim_window(width, height), r = win / 2;
    const int valid_w = width - win + 1, valid_h = height - win + 1;
    windows = double(valid_w) * valid_h;
    const cv::Mat kernel = cv::getGaussianKernel(win, kSsimSigma, CV_64F);
    // Per thread: the luminance of both images, x^2 + y^2, xy, and the four means.
    const int scratch_rows = std::min(kBandRows, valid_h) + win - 1;
    tbb::enumerable_thread_specific<std::array<cv::Mat, 8>> scratch([&] {
      std::array<cv::Mat, 8> m;
      for (cv::Mat& x : m) x.create(scratch_rows, width, CV_64F);
      return m;
    });
    sums = block_sum<Sums>(size_t(valid_h), kBandRows, [&](size_t v0, size_t v1) {
      std::array<cv::Mat, 8>& buf = scratch.local();
      const int own = int(v1 - v0), rows = own + win - 1;
      const bool last = int(v1) == valid_h;
      cv::Mat in[4], mean[4];
      for (int i = 0; i < 4; ++i) {
        in[i] = buf[i].rowRange(0, rows);
        mean[i] = buf[4 + i].rowRange(0, rows);
      }
      Sums s;
      for (int row = 0; row < rows; ++row) {
        const size_t offset = (v0 + row) * row_values;
        double* x = in[0].ptr<double>(row);
        double* y = in[1].ptr<double>(row);
        row_pass(a.pixels.data() + offset, b.pixels.data() + offset, width, stride, want,
                 row < own || last, s, x, y);
        double* squares = in[2].ptr<double>(row);
        double* product = in[3].ptr<double>(row);
        for (int col = 0; col < width; ++col) {
          squares[col] = x[col] * x[col] + y[col] * y[col];
          product[col] = x[col] * y[col];
        }
      }
      for (int i = 0; i < 4; ++i)
        cv::sepFilter2D(in[i], mean[i], CV_64F, kernel, kernel, cv::Point(-1, -1), 0.0,
                        cv::BORDER_REFLECT | cv::BORDER_ISOLATED);
      for (int row = r; row < r + own; ++row) {
        const double* mx = mean[0].ptr<double>(row) + r;
        const double* my = mean[1].ptr<double>(row) + r;
        const double* e2 = mean[2].ptr<double>(row) + r;
        const double* exy = mean[3].ptr<double>(row) + r;
        double band = 0;
        for (int col = 0; col < valid_w; ++col) {
          const double mxy = mx[col] * my[col];
          const double m2 = mx[col] * mx[col] + my[col] * my[col];
          const double covariance = exy[col] - mxy, variances = e2[col] - m2;
          band += ((2 * mxy + kC1) * (2 * covariance + kC2)) / ((m2 + kC1) * (variances + kC2));
        }
        s.ssim += band;
      }
      return s;
    });
  }

  const double values = double(width) * height * nc;
  Measures m;
  m.psnr_srgb8_db = psnr_from_mse(double(sums.squared8) / values, 255.0);
  m.psnr_linear_db = psnr_from_mse(sums.squared_linear / values, 1.0);
  m.ssim = sums.ssim / windows;
  m.mean_abs_change_srgb8 = double(sums.absolute8) / values;
  return m;
}

// ---- checks -----------------------------------------------------------------------------------

std::string describe(const Image& image) {
  return std::to_string(image.width) + "x" + std::to_string(image.height) + "x" +
         std::to_string(image.channels);
}

bool well_formed(const Image& image) {
  return image.width > 0 && image.height > 0 && image.channels > 0 &&
         image.pixels.size() == size_t(image.width) * image.height * image.channels;
}

// Empty when the pair can be compared, else what is wrong.
std::string check_pair(const Image& predicted, const Image& reference) {
  if (!well_formed(predicted) || !well_formed(reference)) {
    if (predicted.empty() || reference.empty())
      return "empty image (predicted " + describe(predicted) + ", reference " +
             describe(reference) + ")";
    return "malformed image: pixel count does not match its size (predicted " +
           describe(predicted) + " with " + std::to_string(predicted.pixels.size()) +
           " values, reference " + describe(reference) + " with " +
           std::to_string(reference.pixels.size()) + " values)";
  }
  if (predicted.width != reference.width || predicted.height != reference.height ||
      predicted.channels != reference.channels)
    return "image sizes differ: predicted " + describe(predicted) + ", reference " +
           describe(reference);
  return {};
}

bool comparable(const Image& a, const Image& b) { return check_pair(a, b).empty(); }

}  // namespace

Expected<Quality> compare(const Image& predicted, const Image& reference) {
  if (std::string what = check_pair(predicted, reference); !what.empty())
    return Error{"compare: " + what};
  const Measures m = measure(predicted, reference, kCodes | kLinear | kSsim);
  return Quality{m.psnr_srgb8_db, m.psnr_linear_db, m.ssim};
}

double psnr_srgb8(const Image& predicted, const Image& reference) {
  if (!comparable(predicted, reference)) return kNaN;
  return measure(predicted, reference, kCodes).psnr_srgb8_db;
}

double psnr_linear(const Image& predicted, const Image& reference) {
  if (!comparable(predicted, reference)) return kNaN;
  return measure(predicted, reference, kLinear).psnr_linear_db;
}

double ssim_luminance(const Image& predicted, const Image& reference) {
  if (!comparable(predicted, reference)) return kNaN;
  return measure(predicted, reference, kSsim).ssim;
}

double mean_abs_change_srgb8(const Image& a, const Image& b) {
  if (!comparable(a, b)) return kNaN;
  return measure(a, b, kCodes).mean_abs_change_srgb8;
}

Image luminance(const Image& rgb) {
  Image y(rgb.width, rgb.height, 1);
  const int ch = rgb.channels;
  for (size_t p = 0; p < y.pixels.size(); ++p) {
    const float* v = &rgb.pixels[p * size_t(ch)];
    const double l = ch >= 3 ? 0.2126 * v[0] + 0.7152 * v[1] + 0.0722 * v[2] : v[0];
    y.pixels[p] = std::isfinite(l) ? float(l) : 0.0f;
  }
  return y;
}

double ghost_share(const Image& predicted, const Image& reference, const Image& lit,
                   const Image& dark) {
  if (!comparable(predicted, reference) || lit.width != predicted.width ||
      lit.height != predicted.height || dark.width != lit.width || dark.height != lit.height ||
      lit.channels != 1 || dark.channels != 1)
    return kNaN;
  const Image yp = luminance(predicted), yr = luminance(reference);
  size_t ghosts = 0;
  for (size_t p = 0; p < yp.pixels.size(); ++p) {
    const double hi = lit.pixels[p], lo = dark.pixels[p];
    if (!(hi > 1e-6 && lo < 0.5 * hi)) continue;  // not contested
    const double at = (yr.pixels[p] - lo) / (hi - lo), ap = (yp.pixels[p] - lo) / (hi - lo);
    if ((at <= 0.15 || at >= 0.85) && ap >= 0.25 && ap <= 0.75) ++ghosts;
  }
  return yp.pixels.empty() ? 0.0 : double(ghosts) / double(yp.pixels.size());
}

}  // namespace vlight::eval
