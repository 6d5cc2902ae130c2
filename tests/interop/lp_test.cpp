#include "vlight/interop/lp.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "test_support.h"
#include "vlight/lightfield/color.h"

namespace vlight::test {
namespace {
using namespace vlight::interop;
namespace fs = std::filesystem;

bool has(const std::vector<std::string>& v, const std::string& s) {
  for (const auto& x : v)
    if (x.find(s) != std::string::npos) return true;
  return false;
}

TEST(Lp, ToleratesWhatRealFilesHold) {
  // Tabs, trailing spaces, CRLF, a blank line, a non-unit vector, a wrong count.
  const std::string text =
      "3\r\n"
      "a.jpg\t0.6 0 0.8   \r\n"
      "\r\n"
      "b.jpg  0 0.6\t0.8\r\n"
      "c.jpg 0 0 2\r\n"
      "d.jpg 0.8 0 0.6\r\n";
  auto lp = parse_lp(text, "dirs.lp");
  ASSERT_TRUE(lp.ok()) << lp.message();
  ASSERT_EQ(lp->entries.size(), 4u);
  EXPECT_EQ(lp->entries[0].file, "a.jpg");
  EXPECT_EQ(lp->entries[1].line, 4);
  EXPECT_NEAR(glm::length(lp->entries[2].direction - glm::dvec3(0, 0, 1)), 0, 1e-15);
  EXPECT_TRUE(has(lp->warnings, "dirs.lp:5: direction not of unit length (2), normalised"));
  EXPECT_TRUE(has(lp->warnings, "dirs.lp:1: header says 3 lights, the file has 4 rows"));
  EXPECT_EQ(lp->warnings.size(), 2u);
}

TEST(Lp, ErrorsNameTheLine) {
  struct Case {
    const char* text;
    const char* message;
  } cases[] = {
      {"", "dirs.lp: no light rows"},
      {"2\n", "dirs.lp: no light rows"},
      {"two\na.jpg 0 0 1\n", "dirs.lp:1: expected the number of lights"},
      {"10001\na.jpg 0 0 1\n", "dirs.lp:1: 10001 lights exceed the limit of 10000"},
      {"1\na.jpg 0 0 0\n", "dirs.lp:2: zero-length light direction"},
      {"2\na.jpg 0 0 1\nb.jpg 0 nan 1\n", "dirs.lp:3: y: not a finite number ('nan')"},
      {"1\na.jpg 0 0\n", "dirs.lp:2: expected 'FILE lx ly lz', got 3 fields"},
      {"1\na.jpg 0 0 1e999\n", "dirs.lp:2: z: not a finite number"},
  };
  for (const auto& c : cases) {
    auto lp = parse_lp(c.text, "dirs.lp");
    ASSERT_FALSE(lp.ok()) << c.text;
    EXPECT_NE(lp.message().find(c.message), std::string::npos) << lp.message();
  }
}

TEST(Lp, RowsNamingMissingFilesAreReported) {
  TempDir dir;
  std::ofstream(dir / "here.jpg") << "x";
  std::ofstream(dir / "dirs.lp") << "2\nhere.jpg 0 0 1\ngone.jpg 0.6 0 0.8\n";
  auto lp = read_lp(dir / "dirs.lp");
  ASSERT_TRUE(lp.ok()) << lp.message();
  EXPECT_EQ(lp->entries.size(), 2u);
  EXPECT_TRUE(has(lp->warnings, ":3: 'gone.jpg' does not exist"));
  EXPECT_FALSE(has(lp->warnings, "here.jpg"));
}

TEST(Lp, WriteReadRoundTrip) {
  TempDir dir;
  std::vector<LpEntry> e = {{"a.jpg", glm::normalize(glm::dvec3(0.1, -0.2, 0.9)), 0},
                            {"b.jpg", glm::dvec3(0, 0, 1), 0}};
  ASSERT_TRUE(write_lp(dir / "out.lp", e).ok());
  auto back = read_lp(dir / "out.lp", /*check_files=*/false);
  ASSERT_TRUE(back.ok()) << back.message();
  ASSERT_EQ(back->entries.size(), 2u);
  EXPECT_TRUE(back->warnings.empty());
  for (int i = 0; i < 2; ++i) {
    EXPECT_EQ(back->entries[i].file, e[i].file);
    EXPECT_NEAR(glm::length(back->entries[i].direction - e[i].direction), 0, 1e-14);
  }
  EXPECT_FALSE(write_lp(dir / "bad.lp", {{"has space.jpg", {0, 0, 1}, 0}}).ok());
  EXPECT_FALSE(fs::exists(dir / "bad.lp"));
}

TEST(Lp, ConventionsFlipYAndZ) {
  EXPECT_EQ(rti_to_rig({0.1, 0.2, 0.9}), glm::dvec3(0.1, -0.2, -0.9));
  EXPECT_EQ(rig_to_rti(rti_to_rig({0.1, 0.2, 0.9})), glm::dvec3(0.1, 0.2, 0.9));
}

TEST(Lp, ReadsTheRtiIconCapture) {
  const fs::path lp_file = fs::path(VLIGHT_SHARED_DIR) / "datasets/rti-icon/dirs.lp";
  if (!fs::exists(lp_file)) GTEST_SKIP() << lp_file << " is absent";
  auto lp = read_lp(lp_file);
  ASSERT_TRUE(lp.ok()) << lp.message();
  EXPECT_EQ(lp->entries.size(), 72u);
  EXPECT_TRUE(lp->warnings.empty()) << lp->warnings[0];
  for (const auto& e : lp->entries) EXPECT_GT(e.direction.z, 0.0);  // all towards the camera
}

}  // namespace
}  // namespace vlight::test

#include "vlight/interop/opencv_bridge.h"

namespace vlight::test {
namespace {

TEST(OpenCvBridge, RoundTripsAndReorders) {
  lightfield::Image img(5, 3, 3);
  for (size_t i = 0; i < img.pixels.size(); ++i) img.pixels[i] = float(i) / 64.0f;
  cv::Mat m = interop::to_mat(img);
  EXPECT_EQ(m.type(), CV_32FC3);
  EXPECT_EQ(m.at<cv::Vec3f>(2, 4)[1], img.at(4, 2, 1));
  EXPECT_EQ(interop::from_mat(m).pixels, img.pixels);
  cv::Mat bgr = interop::to_mat(img, /*bgr=*/true);
  EXPECT_EQ(bgr.at<cv::Vec3f>(1, 1)[0], img.at(1, 1, 2));
  EXPECT_EQ(interop::from_mat(bgr, true).pixels, img.pixels);
  cv::Mat u8(2, 2, CV_8UC1, cv::Scalar(255));
  lightfield::Image g = interop::from_mat(u8);
  EXPECT_EQ(g.channels, 1);
  EXPECT_EQ(g.pixels[3], 1.0f);
}

TEST(ColorToLinear, BuiltInSpacesAndErrors) {
  auto srgb = lightfield::ColorToLinear::create("srgb");
  ASSERT_TRUE(srgb.ok()) << srgb.message();
  lightfield::Image img(1, 1, 3, 0.4613561f);  // sRGB encoding of 0.18
  srgb->apply(img);
  EXPECT_NEAR(img.pixels[0], 0.18f, 1e-4);
  auto lin = lightfield::ColorToLinear::create("linear");
  ASSERT_TRUE(lin.ok());
  lightfield::Image same(1, 1, 3, 0.5f);
  lin->apply(same);
  EXPECT_EQ(same.pixels[0], 0.5f);
  unsetenv("OCIO");
  auto unknown = lightfield::ColorToLinear::create("ACEScg");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.message().find("--ocio"), std::string::npos);
  EXPECT_FALSE(lightfield::ColorToLinear::create("ACEScg", "/nonexistent.ocio").ok());
}

}  // namespace
}  // namespace vlight::test

#include <OpenImageIO/imageio.h>

#include "vlight/interop/layers_exr.h"

namespace vlight::test {
namespace {

TEST(LayersExr, ChannelGroupsAreNamed) {
  TempDir dir;
  lightfield::FrameLayers l;
  l.S = lightfield::Image(4, 2, 3, 0.5f);
  l.M = lightfield::Image(4, 2, 1, 1.0f);
  l.K = lightfield::Image(4, 2, 1, 0.25f);
  l.A = lightfield::Image(4, 2, 3, 0.125f);
  l.I = lightfield::Image(4, 2, 3, 0.75f);
  ASSERT_TRUE(interop::write_layers_exr(dir / "l.exr", l).ok());
  auto in = OIIO::ImageInput::open((dir / "l.exr").string());
  ASSERT_TRUE(in);
  const auto& names = in->spec().channelnames;
  const std::vector<std::string> expect = {"S.R", "S.G", "S.B", "M.Y", "K.Y", "A.R",
                                           "A.G", "A.B", "I.R", "I.G", "I.B"};
  // OpenEXR stores channels sorted by name; every one must be there.
  ASSERT_EQ(names.size(), expect.size());
  for (const auto& e : expect)
    EXPECT_NE(std::find(names.begin(), names.end(), e), names.end()) << e;
  std::vector<float> px(4 * 2 * 11);
  ASSERT_TRUE(in->read_image(0, 0, 0, 11, OIIO::TypeDesc::FLOAT, px.data()));
  const int k = int(std::find(names.begin(), names.end(), "K.Y") - names.begin());
  EXPECT_EQ(px[k], 0.25f);
  l.K = lightfield::Image(3, 2, 1);
  EXPECT_FALSE(interop::write_layers_exr(dir / "bad.exr", l).ok());
}

}  // namespace
}  // namespace vlight::test
