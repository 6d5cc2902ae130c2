// Image quality metrics (vlight/eval/metrics.h): PSNR on 8-bit sRGB and linear values, SSIM of
// luminance, mean absolute frame change.
#include "vlight/eval/metrics.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "vlight/lightfield/reflectance_model.h"

namespace vlight::eval {
namespace {

using lightfield::Image;
using lightfield::srgb_decode;
using lightfield::srgb_encode;

constexpr unsigned kSeed = 20240611;

// The documented 8-bit code of one linear value.
int code_of(float x) {
  if (!std::isfinite(x) || !(x > 0.0f)) return 0;
  return std::min(255, int(std::floor(double(srgb_encode(std::min(x, 1.0f))) * 255.0 + 0.5)));
}

// Linear value whose code is exactly `code` (the centre of its interval).
float linear_of_code(int code) { return srgb_decode(float(code) / 255.0f); }

// A textured RGB image given by its 8-bit codes in [lo, hi].
std::vector<int> random_codes(int w, int h, int lo, int hi, std::mt19937& rng) {
  std::uniform_int_distribution<int> d(lo, hi);
  std::vector<int> codes(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        // A smooth gradient plus texture, so that SSIM windows see structure.
        const int smooth = lo + (hi - lo) * (x + y + 7 * c) / (w + h + 14);
        codes[(size_t(y) * w + x) * 3 + c] = std::clamp((smooth + d(rng)) / 2, lo, hi);
      }
  return codes;
}

Image from_codes(int w, int h, const std::vector<int>& codes) {
  Image image(w, h, 3);
  for (size_t i = 0; i < codes.size(); ++i) image.pixels[i] = linear_of_code(codes[i]);
  return image;
}

TEST(MetricsCodes, LinearOfCodeRoundTrips) {
  for (int k = 0; k < 256; ++k) EXPECT_EQ(code_of(linear_of_code(k)), k) << k;
}

TEST(MetricsCodes, TableMatchesTheDocumentedFormula) {
  // Values at and around every rounding threshold, plus random values over the whole range.
  std::vector<float> values = {0.0f, -0.0f, 1e-30f, 1.0f, 0.99999994f, 1.5f, 1e30f, -1.0f};
  for (int k = 0; k < 255; ++k) {
    float t = srgb_decode((float(k) + 0.5f) / 255.0f);
    for (int i = 0; i < 6; ++i) t = std::nextafter(t, 0.0f);
    for (int i = 0; i < 12; ++i, t = std::nextafter(t, 2.0f)) values.push_back(t);
  }
  std::mt19937 rng(kSeed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (int i = 0; i < 20000; ++i) values.push_back(u(rng));
  for (int i = 0; i < 20000; ++i) values.push_back(std::pow(u(rng), 6.0f));  // dense near 0

  const Image black(1, 1, 1, 0.0f);
  for (float v : values) {
    const Image one(1, 1, 1, v);
    ASSERT_EQ(mean_abs_change_srgb8(one, black), double(code_of(v))) << "value " << v;
  }
}

TEST(MetricsPsnr, IdenticalImagesReportTheIdenticalValue) {
  std::mt19937 rng(kSeed);
  const Image a = from_codes(64, 48, random_codes(64, 48, 0, 255, rng));
  EXPECT_EQ(psnr_srgb8(a, a), kIdenticalDb);
  EXPECT_EQ(psnr_linear(a, a), kIdenticalDb);
  EXPECT_NEAR(ssim_luminance(a, a), 1.0, 1e-12);
  auto q = compare(a, a);
  ASSERT_TRUE(q.ok()) << q.message();
  EXPECT_EQ(q->psnr_srgb8_db, kIdenticalDb);
  EXPECT_EQ(q->psnr_linear_db, kIdenticalDb);
  EXPECT_NEAR(q->ssim, 1.0, 1e-12);
}

TEST(MetricsPsnr, KnownEightBitErrorGivesKnownPsnr) {
  std::mt19937 rng(kSeed);
  const int w = 40, h = 30;
  const std::vector<int> ref = random_codes(w, h, 10, 245, rng);
  // +-1, +-2, +-3 on R, G, B with a checkerboard sign: MSE = (1 + 4 + 9) / 3 exactly.
  std::vector<int> pred = ref;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c)
        pred[(size_t(y) * w + x) * 3 + c] += ((x + y) % 2 ? 1 : -1) * (c + 1);
  const Image a = from_codes(w, h, pred), b = from_codes(w, h, ref);
  const double expected = 10 * std::log10(255.0 * 255.0 / (14.0 / 3.0));
  EXPECT_NEAR(psnr_srgb8(a, b), expected, 0.01);
  EXPECT_NEAR(psnr_srgb8(a, b), expected, 1e-9);  // in fact exact: integer squared errors
  EXPECT_DOUBLE_EQ(mean_abs_change_srgb8(a, b), 2.0);
}

TEST(MetricsPsnr, LinearOffsetGivesKnownPsnr) {
  std::mt19937 rng(kSeed);
  std::uniform_real_distribution<float> u(0.0f, 0.9f);
  Image a(50, 20, 3), b(50, 20, 3);
  for (size_t i = 0; i < a.size(); ++i) {
    a.pixels[i] = u(rng);
    b.pixels[i] = a.pixels[i] + 0.01f;
  }
  EXPECT_NEAR(psnr_linear(a, b), 40.0, 1e-3);
  EXPECT_NEAR(psnr_linear(b, a), 40.0, 1e-3);

  // Exactly representable values: an offset of 1/128 gives 20 log10(128) with no rounding.
  for (size_t i = 0; i < a.size(); ++i) {
    a.pixels[i] = float(i % 700) / 1024.0f;
    b.pixels[i] = a.pixels[i] + 1.0f / 128;
  }
  EXPECT_NEAR(psnr_linear(a, b), 20 * std::log10(128.0), 1e-12);
}

TEST(MetricsPsnr, LinearValuesAreNotClampedAndOnlyColourChannelsCount) {
  // HDR values above 1 count as they are; alpha is ignored.
  Image a(4, 4, 4, 2.0f), b(4, 4, 4, 2.0f);
  for (int y = 0; y < 4; ++y)
    for (int x = 0; x < 4; ++x) {
      a.at(x, y, 0) = 3.0f;  // error 1 on one of three colour channels
      a.at(x, y, 3) = 0.0f;  // alpha differs wildly: ignored
    }
  EXPECT_NEAR(psnr_linear(a, b), 10 * std::log10(3.0), 1e-12);
  EXPECT_EQ(psnr_srgb8(a, b), kIdenticalDb);  // both clip to 255
}

TEST(MetricsPsnr, TinyLinearDifferencesAreCappedAtTheIdenticalValue) {
  Image a(8, 8, 3, 0.5f), b(8, 8, 3, 0.5f);
  b.pixels[0] = std::nextafter(0.5f, 1.0f);
  EXPECT_EQ(psnr_linear(a, b), kIdenticalDb);
}

TEST(MetricsSsim, ConstantImagesMatchTheAnalyticLuminanceTerm) {
  // No structure: sigma = 0, so SSIM = (2 mx my + C1) / (mx^2 + my^2 + C1).
  const double c1 = (0.01 * 255) * (0.01 * 255);
  for (auto [w, h] : {std::pair{32, 24}, std::pair{11, 11}, std::pair{5, 7}, std::pair{1, 1}}) {
    const Image a(w, h, 3, linear_of_code(100)), b(w, h, 3, linear_of_code(120));
    const double ya = 0.2126 * 100 + 0.7152 * 100 + 0.0722 * 100;
    const double yb = 0.2126 * 120 + 0.7152 * 120 + 0.0722 * 120;
    const double expected = (2 * ya * yb + c1) / (ya * ya + yb * yb + c1);
    EXPECT_NEAR(ssim_luminance(a, b), expected, 1e-9) << w << "x" << h;
    EXPECT_LT(ssim_luminance(a, b), 1.0);
  }
}

TEST(MetricsSsim, DecreasesMonotonicallyWithNoise) {
  std::mt19937 rng(kSeed);
  const int w = 96, h = 64;
  const std::vector<int> ref = random_codes(w, h, 30, 225, rng);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<double> noise(ref.size());
  for (double& v : noise) v = n(rng);
  const Image b = from_codes(w, h, ref);
  double previous = ssim_luminance(b, b);
  EXPECT_NEAR(previous, 1.0, 1e-12);
  for (double sigma : {1.0, 2.0, 4.0, 8.0, 16.0, 32.0}) {
    std::vector<int> pred = ref;
    for (size_t i = 0; i < pred.size(); ++i)
      pred[i] = std::clamp(int(std::lround(pred[i] + sigma * noise[i])), 0, 255);
    const double s = ssim_luminance(from_codes(w, h, pred), b);
    EXPECT_LT(s, previous) << "sigma " << sigma;
    EXPECT_GT(s, -1.0);
    previous = s;
  }
}

TEST(MetricsSsim, IsSymmetric) {
  std::mt19937 rng(kSeed);
  const Image a = from_codes(70, 50, random_codes(70, 50, 0, 255, rng));
  const Image b = from_codes(70, 50, random_codes(70, 50, 0, 255, rng));
  const double ab = ssim_luminance(a, b), ba = ssim_luminance(b, a);
  EXPECT_NEAR(ab, ba, 1e-12);
  EXPECT_LT(ab, 1.0);
}

TEST(MetricsSsim, SmallImagesUseASmallerWindow) {
  std::mt19937 rng(kSeed);
  for (auto [w, h] : {std::pair{10, 10}, std::pair{5, 40}, std::pair{2, 3}, std::pair{1, 9}}) {
    const Image a = from_codes(w, h, random_codes(w, h, 0, 255, rng));
    const Image b = from_codes(w, h, random_codes(w, h, 0, 255, rng));
    EXPECT_NEAR(ssim_luminance(a, a), 1.0, 1e-12) << w << "x" << h;
    const double s = ssim_luminance(a, b);
    EXPECT_TRUE(std::isfinite(s)) << w << "x" << h;
    EXPECT_LT(s, 1.0) << w << "x" << h;
  }
}

TEST(MetricsSsim, SingleChannelImagesUseTheirOnlyChannel) {
  Image a(16, 16, 1, linear_of_code(50)), b(16, 16, 1, linear_of_code(60));
  const double c1 = (0.01 * 255) * (0.01 * 255);
  EXPECT_NEAR(ssim_luminance(a, b), (2.0 * 50 * 60 + c1) / (50.0 * 50 + 60.0 * 60 + c1), 1e-9);
}

TEST(MetricsChange, IdenticalIsZeroAndAKnownShiftIsKnown) {
  std::mt19937 rng(kSeed);
  const int w = 33, h = 17;
  const std::vector<int> codes = random_codes(w, h, 20, 200, rng);
  const Image a = from_codes(w, h, codes);
  EXPECT_EQ(mean_abs_change_srgb8(a, a), 0.0);
  std::vector<int> shifted = codes;
  for (int& c : shifted) c += 7;
  EXPECT_DOUBLE_EQ(mean_abs_change_srgb8(a, from_codes(w, h, shifted)), 7.0);
  EXPECT_DOUBLE_EQ(mean_abs_change_srgb8(from_codes(w, h, shifted), a), 7.0);
}

TEST(MetricsCompare, AgreesWithTheSingleMetrics) {
  std::mt19937 rng(kSeed);
  const Image a = from_codes(80, 45, random_codes(80, 45, 0, 255, rng));
  const Image b = from_codes(80, 45, random_codes(80, 45, 0, 255, rng));
  auto q = compare(a, b);
  ASSERT_TRUE(q.ok()) << q.message();
  EXPECT_EQ(q->psnr_srgb8_db, psnr_srgb8(a, b));
  EXPECT_EQ(q->psnr_linear_db, psnr_linear(a, b));
  EXPECT_EQ(q->ssim, ssim_luminance(a, b));
}

TEST(MetricsCompare, MismatchedOrEmptyImagesAreErrors) {
  const Image a(16, 8, 3, 0.5f), wider(17, 8, 3, 0.5f), grey(16, 8, 1, 0.5f);
  auto q = compare(a, wider);
  ASSERT_FALSE(q.ok());
  EXPECT_NE(q.message().find("sizes differ"), std::string::npos) << q.message();
  EXPECT_NE(q.message().find("16x8x3"), std::string::npos) << q.message();
  EXPECT_NE(q.message().find("17x8x3"), std::string::npos) << q.message();
  EXPECT_FALSE(compare(a, grey).ok());

  auto e = compare(Image(), Image());
  ASSERT_FALSE(e.ok());
  EXPECT_NE(e.message().find("empty"), std::string::npos) << e.message();
  EXPECT_FALSE(compare(a, Image()).ok());

  Image broken = a;
  broken.pixels.pop_back();
  auto m = compare(broken, a);
  ASSERT_FALSE(m.ok());
  EXPECT_NE(m.message().find("malformed"), std::string::npos) << m.message();

  // The unchecked functions give NaN for pairs compare() refuses.
  EXPECT_TRUE(std::isnan(psnr_srgb8(a, wider)));
  EXPECT_TRUE(std::isnan(psnr_linear(a, wider)));
  EXPECT_TRUE(std::isnan(ssim_luminance(a, wider)));
  EXPECT_TRUE(std::isnan(mean_abs_change_srgb8(a, grey)));
}

TEST(MetricsCompare, NonFiniteValuesCountAsZero) {
  std::mt19937 rng(kSeed);
  Image a = from_codes(24, 24, random_codes(24, 24, 0, 255, rng));
  Image zeroed = a;
  const float bad[] = {std::numeric_limits<float>::quiet_NaN(),
                       std::numeric_limits<float>::infinity(),
                       -std::numeric_limits<float>::infinity()};
  for (size_t i = 0; i < a.size(); i += 5) {
    a.pixels[i] = bad[(i / 5) % 3];
    zeroed.pixels[i] = 0.0f;
  }
  auto q = compare(a, zeroed);
  ASSERT_TRUE(q.ok()) << q.message();
  EXPECT_EQ(q->psnr_srgb8_db, kIdenticalDb);
  EXPECT_EQ(q->psnr_linear_db, kIdenticalDb);
  EXPECT_NEAR(q->ssim, 1.0, 1e-12);

  const Image other = from_codes(24, 24, random_codes(24, 24, 0, 255, rng));
  auto r = compare(a, other);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_TRUE(std::isfinite(r->psnr_srgb8_db));
  EXPECT_TRUE(std::isfinite(r->psnr_linear_db));
  EXPECT_TRUE(std::isfinite(r->ssim));
  EXPECT_TRUE(std::isfinite(mean_abs_change_srgb8(a, other)));
  const Image all_nan(24, 24, 3, std::numeric_limits<float>::quiet_NaN());
  EXPECT_TRUE(std::isfinite(ssim_luminance(all_nan, other)));
  EXPECT_EQ(ssim_luminance(all_nan, Image(24, 24, 3, 0.0f)), 1.0);
}

}  // namespace
}  // namespace vlight::eval
