#include "vlight/lightfield/compositor.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "test_support.h"
#include "vlight/lightfield/display.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

TEST(Compositor, Equation1) {
  // I = (1 - t) M K S + t A, per pixel and channel.
  const int w = 3, h = 1;
  std::vector<float> S = {1, 2, 3, 4, 5, 6, 0.5f, 0.5f, 0.5f};
  std::vector<float> A = {0.2f, 0.2f, 0.2f, 1, 1, 1, 0, 0, 0};
  std::vector<float> M = {1.0f, 0.5f, 0.25f}, K = {1.0f, 1.0f, 0.0f};
  std::vector<float> out(9);
  composite({w, h, S.data(), M.data(), K.data(), A.data()}, 0.25, out.data());
  EXPECT_NEAR(out[0], 0.75 * 1 + 0.25 * 0.2, 1e-6);
  EXPECT_NEAR(out[4], 0.75 * 0.5 * 5 + 0.25 * 1, 1e-6);
  EXPECT_NEAR(out[8], 0.0, 1e-6);
  // Null layers: M = K = 1, A = 0; t = 0 gives S back.
  composite({w, h, S.data(), nullptr, nullptr, nullptr}, 0.0, out.data());
  for (int i = 0; i < 9; ++i) EXPECT_EQ(out[i], S[i]);
  // Non-finite inputs never reach the output.
  S[1] = NAN;
  S[2] = INFINITY;
  composite({w, h, S.data(), nullptr, nullptr, A.data()}, 0.5, out.data());
  EXPECT_EQ(out[1], 0.0f);
  EXPECT_EQ(out[2], 0.0f);
}

TEST(Compositor, Equation2AtItsBreakpoints) {
  const float t1 = 0.2f, t2 = 0.6f, m0 = 0.3f;
  EXPECT_EQ(shadow_factor(0.0f, t1, t2, m0), m0);
  EXPECT_EQ(shadow_factor(0.1999f, t1, t2, m0), m0);
  EXPECT_EQ(shadow_factor(t1, t1, t2, m0), m0);  // l = t1: ramp starts at M0
  EXPECT_NEAR(shadow_factor(0.4f, t1, t2, m0), m0 + (1 - m0) * 0.5f, 1e-6);  // mid-ramp
  EXPECT_NEAR(shadow_factor(0.5999f, t1, t2, m0), 1.0f, 1e-3);               // continuous at t2
  EXPECT_EQ(shadow_factor(t2, t1, t2, m0), 1.0f);
  EXPECT_EQ(shadow_factor(5.0f, t1, t2, m0), 1.0f);
  EXPECT_EQ(shadow_factor(NAN, t1, t2, m0), m0);
  std::vector<float> l = {0.0f, 0.4f, 1.0f}, out(3);
  shadow_image(l.data(), 3, t1, t2, m0, out.data());
  EXPECT_EQ(out[0], m0);
  EXPECT_NEAR(out[1], 0.65f, 1e-6);
  EXPECT_EQ(out[2], 1.0f);
}

TEST(DisplayTransform, BuiltInSrgbMatchesTheStandard) {
  unsetenv("OCIO");
  auto d = DisplayTransform::create();
  ASSERT_TRUE(d.ok()) << d.message();
  Image img(5, 1, 3);
  float in[5] = {0.0f, 0.0031308f, 0.18f, 1.0f, 4.0f};
  for (int i = 0; i < 5; ++i)
    for (int c = 0; c < 3; ++c) img.at(i, 0, c) = in[i];
  img.at(0, 0, 1) = NAN;
  d->apply(img);
  auto srgb = [](double x) {
    return x <= 0.0031308 ? 12.92 * x : 1.055 * std::pow(x, 1 / 2.4) - 0.055;
  };
  EXPECT_NEAR(img.at(0, 0, 0), 0.0, 1e-6);
  EXPECT_EQ(img.at(0, 0, 1), 0.0f);  // NaN -> 0
  EXPECT_NEAR(img.at(1, 0, 0), srgb(0.0031308), 1e-4);
  EXPECT_NEAR(img.at(2, 0, 0), srgb(0.18), 1e-4);  // 0.4614
  EXPECT_NEAR(img.at(3, 0, 0), 1.0, 1e-5);
  EXPECT_EQ(img.at(4, 0, 0), 1.0f);  // clamped
  std::vector<uint8_t> bytes;
  Image mid(1, 1, 3, 0.18f);
  d->to_srgb8(mid, &bytes);
  EXPECT_EQ(bytes[0], 118);  // round(0.4614 * 255)
}

// The viewer's table path against the exact one: within one code value, alpha opaque, NaN
// black, values past the half-float range saturated; widths that leave a scalar tail.
TEST(DisplayTransform, Rgba8TableAgreesWithTheExactPath) {
  unsetenv("OCIO");
  auto d = DisplayTransform::create();
  ASSERT_TRUE(d.ok()) << d.message();
  EXPECT_TRUE(d->per_channel());
  Image img(37, 9, 3);
  std::mt19937 r(5);
  std::uniform_real_distribution<float> u(-0.1f, 1.5f);
  for (float& v : img.pixels) v = u(r);
  for (int i = 0; i < 256; ++i)  // a sweep over every code value's neighbourhood
    img.pixels[i] = std::pow((i + 0.5f) / 256.0f, 2.2f);
  img.pixels[300] = NAN;
  img.pixels[301] = 1e6f;
  img.pixels[302] = -1e6f;
  std::vector<uint8_t> exact;
  d->to_srgb8(img, &exact);
  std::vector<uint8_t> rgba(size_t(img.width) * img.height * 4, 7);
  d->to_rgba8(img, rgba.data());
  int differ = 0;
  for (size_t p = 0; p < size_t(img.width) * img.height; ++p) {
    ASSERT_EQ(rgba[4 * p + 3], 255);
    for (int c = 0; c < 3; ++c) {
      const int a = rgba[4 * p + c], b = exact[3 * p + c];
      ASSERT_LE(std::abs(a - b), 1) << "value " << img.pixels[3 * p + c];
      differ += a != b;
    }
  }
  EXPECT_LT(differ, int(exact.size() / 100));  // half rounding moves only values near a code edge
  EXPECT_EQ(rgba[4 * 100 + 0], 0);             // NaN
  EXPECT_EQ(rgba[4 * 100 + 1], 255);           // 1e6
  EXPECT_EQ(rgba[4 * 100 + 2], 0);             // -1e6
}

TEST(DisplayTransform, HonoursOcioEnvironment) {
  setenv("OCIO", "/nonexistent/config.ocio", 1);
  auto d = DisplayTransform::create();
  unsetenv("OCIO");
  ASSERT_FALSE(d.ok());
  EXPECT_NE(d.message().find("/nonexistent/config.ocio"), std::string::npos);
}

}  // namespace
}  // namespace vlight::test

namespace vlight::test {
namespace {

TEST(DisplayTransform, UsesTheConfigNamedByOcio) {
  TempDir dir;
  const auto cfg = dir / "identity.ocio";
  FILE* f = std::fopen(cfg.c_str(), "w");
  std::fputs(
      "ocio_profile_version: 2\n"
      "roles:\n  default: raw\n  scene_linear: raw\n"
      "displays:\n  identity:\n    - !<View> {name: Raw, colorspace: raw}\n"
      "active_displays: []\nactive_views: []\n"
      "colorspaces:\n  - !<ColorSpace>\n    name: raw\n    isdata: true\n",
      f);
  std::fclose(f);
  setenv("OCIO", cfg.c_str(), 1);
  auto d = lightfield::DisplayTransform::create();
  unsetenv("OCIO");
  ASSERT_TRUE(d.ok()) << d.message();
  EXPECT_NE(d->description().find("identity"), std::string::npos) << d->description();
  lightfield::Image img(1, 1, 3, 0.18f);
  d->apply(img);
  EXPECT_NEAR(img.pixels[0], 0.18f, 1e-6);  // the config's Raw view: no transfer function
}

}  // namespace
}  // namespace vlight::test
