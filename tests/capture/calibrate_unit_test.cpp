// capture calibrate on drawn photographs (issue 16): a dark disc on a bright background with a
// Gaussian highlight where a light would put it; what bad input gives.
#include <gtest/gtest.h>

#include <cmath>

#include "test_support.h"
#include "vlight/capture/calibrate.h"
#include "vlight/interop/lp.h"
#include "vlight/lightfield/image.h"

namespace vlight::capture {
namespace {
namespace fs = std::filesystem;
using lightfield::Image;

// A W x H photograph of a disc (centre cx, cy, radius r; 4 x 4 supersampled edge) with a
// highlight at (hx, hy) (sigma 1.2 px; none when hx < 0).
Image photo(int w, int h, double cx, double cy, double r, double hx, double hy) {
  Image img(w, h, 3);
  for (int j = 0; j < h; ++j)
    for (int i = 0; i < w; ++i) {
      double inside = 0;
      for (int s = 0; s < 16; ++s) {
        const double x = i + (s % 4 + 0.5) / 4, y = j + (s / 4 + 0.5) / 4;
        inside += (x - cx) * (x - cx) + (y - cy) * (y - cy) < r * r ? 1.0 / 16 : 0.0;
      }
      double v = 0.5 * (1 - inside) + 0.01 * inside;
      if (hx >= 0) {
        const double dx = i + 0.5 - hx, dy = j + 0.5 - hy;
        v += inside * 4.0 * std::exp(-(dx * dx + dy * dy) / (2 * 1.2 * 1.2));
      }
      for (int c = 0; c < 3; ++c) img.at(i, j, c) = float(v);
    }
  return img;
}

// Photographs lit from a ring of directions: highlight offsets within half the radius.
std::vector<Image> ring(int n, int w, int h, double cx, double cy, double r) {
  std::vector<Image> out;
  for (int k = 0; k < n; ++k) {
    const double a = 2 * M_PI * k / n, d = 0.4 * r;
    out.push_back(photo(w, h, cx, cy, r, cx + d * std::cos(a), cy + d * std::sin(a)));
  }
  return out;
}

std::vector<std::string> names(size_t n) {
  std::vector<std::string> v;
  for (size_t i = 0; i < n; ++i) v.push_back("p" + std::to_string(i) + ".png");
  return v;
}

CalibrateOptions quiet() {
  CalibrateOptions o;
  o.progress = false;
  return o;
}

TEST(CalibrateUnit, FindsTheSphereAndItsHighlights) {
  const auto images = ring(8, 96, 80, 47.3, 39.6, 20.0);
  auto cal = calibrate_images(images, names(8), quiet());
  ASSERT_TRUE(cal.ok()) << cal.message();
  ASSERT_EQ(cal->spheres.size(), 1u);
  EXPECT_NEAR(cal->spheres[0].outline.center.x, 47.3, 0.05);
  EXPECT_NEAR(cal->spheres[0].outline.center.y, 39.6, 0.05);
  EXPECT_NEAR(cal->spheres[0].outline.radius, 20.0, 0.1);
  ASSERT_EQ(cal->lights.size(), 8u);
  for (int k = 0; k < 8; ++k) {
    const double a = 2 * M_PI * k / 8;
    const glm::dvec2 h = *cal->lights[size_t(k)].highlights[0];
    EXPECT_NEAR(h.x, 47.3 + 8 * std::cos(a), 0.02) << k;
    EXPECT_NEAR(h.y, 39.6 + 8 * std::sin(a), 0.02) << k;
    // Orthographic: the normal at 0.4 r from the centre, the light its mirror image of the view
    // (towards the camera, -z).
    const glm::dvec3 n(0.4 * std::cos(a), 0.4 * std::sin(a), -std::sqrt(1 - 0.16)), v(0, 0, -1);
    const glm::dvec3 want = 2 * glm::dot(n, v) * n - v, got = cal->lights[size_t(k)].direction;
    EXPECT_LT(glm::length(got - want), 0.01) << k;  // the drawn radius to 0.1 px: 0.4-0.6 degrees
  }
}

// Photographs far brighter than a half float holds (a float EXR scaled by 10^5) give the same
// highlights, as accurately: nothing on the way (the kept survey included) is stored as halves.
TEST(CalibrateUnit, PhotographsBeyondTheHalfRangeGiveTheSameHighlights) {
  const auto images = ring(8, 96, 80, 47.3, 39.6, 20.0);
  auto bright = images;
  for (Image& img : bright)
    for (float& v : img.pixels) v *= 1e5f;
  auto a = calibrate_images(images, names(8), quiet());
  auto b = calibrate_images(bright, names(8), quiet());
  ASSERT_TRUE(a.ok()) << a.message();
  ASSERT_TRUE(b.ok()) << b.message();
  ASSERT_EQ(b->lights.size(), 8u);
  for (size_t k = 0; k < 8; ++k) {
    const double an = 2 * M_PI * double(k) / 8;
    const glm::dvec2 want(47.3 + 8 * std::cos(an), 39.6 + 8 * std::sin(an));
    EXPECT_LT(glm::length(*b->lights[k].highlights[0] - want), 0.02) << k;
    EXPECT_LT(glm::length(*a->lights[k].highlights[0] - *b->lights[k].highlights[0]), 1e-3) << k;
  }
  EXPECT_NEAR(b->mean.pixels[0], 1e5f * a->mean.pixels[0], 1e5f * a->mean.pixels[0] * 1e-4f);
}

TEST(CalibrateUnit, BadInputIsNamed) {
  auto images = ring(6, 96, 80, 47.3, 39.6, 20.0);
  // A photograph without a highlight: an error naming it, or with skip_bad, left out.
  images[2] = photo(96, 80, 47.3, 39.6, 20.0, -1, -1);
  auto cal = calibrate_images(images, names(6), quiet());
  ASSERT_FALSE(cal.ok());
  EXPECT_EQ(cal.message(), "p2.png: sphere 1: no highlight");
  CalibrateOptions skip = quiet();
  skip.skip_bad = true;
  cal = calibrate_images(images, names(6), skip);
  ASSERT_TRUE(cal.ok()) << cal.message();
  EXPECT_EQ(cal->lights.size(), 5u);
  ASSERT_EQ(cal->rejected.size(), 1u);
  EXPECT_EQ(cal->rejected[0].file, "p2.png");
  // A photograph of another size.
  images[2] = photo(90, 80, 47.3, 39.6, 20.0, 50, 40);
  cal = calibrate_images(images, names(6), quiet());
  ASSERT_FALSE(cal.ok());
  EXPECT_EQ(cal.message(), "p2.png: 90x80, not the first photograph's 96x80");
  // No sphere at all.
  std::vector<Image> plain(4, Image(64, 48, 3, 0.3f));
  cal = calibrate_images(plain, names(4), quiet());
  ASSERT_FALSE(cal.ok());
  EXPECT_NE(cal.message().find("no sphere found"), std::string::npos) << cal.message();
  // A sphere cut by the edge.
  const auto edge = ring(6, 96, 80, 12.0, 39.6, 20.0);
  CalibrateOptions given = quiet();
  given.spheres = {{{12.0, 39.6}, 20.0}};
  cal = calibrate_images(edge, names(6), given);
  ASSERT_FALSE(cal.ok());
  EXPECT_NE(cal.message().find("touches the photograph's edge"), std::string::npos)
      << cal.message();
  // Two highlights on one sphere.
  images = ring(6, 96, 80, 47.3, 39.6, 20.0);
  Image two = photo(96, 80, 47.3, 39.6, 20.0, 40, 39.6);
  const Image other = photo(96, 80, 47.3, 39.6, 20.0, 55, 39.6);
  for (size_t p = 0; p < two.pixels.size(); ++p)
    two.pixels[p] = std::max(two.pixels[p], other.pixels[p]);
  images[4] = two;
  cal = calibrate_images(images, names(6), quiet());
  ASSERT_FALSE(cal.ok());
  EXPECT_EQ(cal.message(), "p4.png: sphere 1: two highlights (ambiguous)");
  // With skip_bad, a bad photograph first in name order is left out too (and the others keep
  // their size, the most common one).
  images = ring(6, 96, 80, 47.3, 39.6, 20.0);
  images[0] = photo(90, 80, 47.3, 39.6, 20.0, 50, 40);
  cal = calibrate_images(images, names(6), skip);
  ASSERT_TRUE(cal.ok()) << cal.message();
  EXPECT_EQ(cal->lights.size(), 5u);
  ASSERT_EQ(cal->rejected.size(), 1u);
  EXPECT_EQ(cal->rejected[0].file, "p0.png");
  // Of two bad photographs, the first in name order is the one named, every time.
  images = ring(8, 96, 80, 47.3, 39.6, 20.0);
  images[3] = images[6] = photo(96, 80, 47.3, 39.6, 20.0, -1, -1);
  for (int run = 0; run < 4; ++run) {
    cal = calibrate_images(images, names(8), quiet());
    ASSERT_FALSE(cal.ok());
    EXPECT_EQ(cal.message(), "p3.png: sphere 1: no highlight");
  }
  // A given outline far from any sphere is refused, not "refined" somewhere else.
  given.spheres = {{{30.0, 30.0}, 8.0}};
  cal = calibrate_images(ring(6, 96, 80, 60.0, 40.0, 20.0), names(6), given);
  ASSERT_FALSE(cal.ok());
  EXPECT_NE(cal.message().find("no clear outline near"), std::string::npos) << cal.message();
  // No photographs; a folder without any.
  EXPECT_FALSE(calibrate_images({}, {}, quiet()).ok());
  test::TempDir dir;
  auto none = list_photographs(dir.path());
  ASSERT_FALSE(none.ok());
  EXPECT_NE(none.message().find("holds no photographs"), std::string::npos);
}

TEST(CalibrateUnit, WritesWhatIngestReads) {
  const auto images = ring(6, 96, 80, 47.3, 39.6, 20.0);
  auto cal = calibrate_images(images, names(6), quiet());
  ASSERT_TRUE(cal.ok()) << cal.message();
  test::TempDir dir;
  ASSERT_TRUE(write_calibration(dir / "l.lp", *cal).ok());
  auto lp = interop::read_lp(dir / "l.lp", false);  // what ingest --lp reads
  ASSERT_TRUE(lp.ok()) << lp.message();
  ASSERT_EQ(lp->entries.size(), 6u);
  for (size_t i = 0; i < 6; ++i) {
    EXPECT_EQ(lp->entries[i].file, cal->lights[i].file);
    EXPECT_LT(glm::length(interop::rti_to_rig(lp->entries[i].direction) - cal->lights[i].direction),
              1e-9);
  }
  auto csv = write_calibration(dir / "l.csv", *cal);  // directions only: no positions
  ASSERT_FALSE(csv.ok());
  EXPECT_NE(csv.message().find("positions need two spheres"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "l.csv"));
  ASSERT_TRUE(draw_calibration(dir / "check.png", *cal).ok());
  EXPECT_GT(fs::file_size(dir / "check.png"), 100u);
  EXPECT_NE(calibration_json(*cal).find("\"highlights_px\""), std::string::npos);
}

}  // namespace
}  // namespace vlight::capture
