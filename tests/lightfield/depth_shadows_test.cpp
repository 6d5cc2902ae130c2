// depth-shadows (issue 13, shadows re-projected from the depth map): a block standing on the
// ground casts a hard shadow that shifts between the captured lights; blending only the images
// whose shadow agrees with the query's, cast from the depth map, puts one shadow where the truth
// has it instead of delaunay's cross-faded copies. Exact at captured lights; a package without a
// depth map is refused, naming the field.
#include <gtest/gtest.h>

#include <cmath>

#include "lightfield_fixtures.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
namespace fs = std::filesystem;

constexpr int kW = 96, kH = 72;
constexpr double kGround = 1.0, kTop = 0.7, kHalf = 0.03;  // the block: |x|, |y| < kHalf

// What pixel (x, y) of a w x h image sees (the camera at the rig origin looking +z): the
// block's top or the ground, and the distance along the ray.
glm::dvec3 surface(int x, int y, int w, int h, double* depth) {
  const Camera cam = Camera::from_fov(w, h, 20.0);
  const glm::dvec3 r = cam.ray_direction_rig(x + 0.5, y + 0.5);
  const glm::dvec3 top = r * (kTop / r.z);
  const bool on_top = std::abs(top.x) < kHalf && std::abs(top.y) < kHalf;
  const glm::dvec3 p = on_top ? top : r * (kGround / r.z);
  *depth = glm::length(p);
  return p;
}

// The scene lit by a point light at `light`: the top 0.8, the ground 0.6, 0.05 in the block's
// shadow (the segment to the light passes through the block), no fall-off.
Image scene(const glm::dvec3& light, int w = kW, int h = kH) {
  Image img(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      double d;
      const glm::dvec3 p = surface(x, y, w, h, &d);
      float v = p.z < kGround - 1e-9 ? 0.8f : 0.6f;
      for (int k = 1; k < 256 && v == 0.6f; ++k) {
        const glm::dvec3 q = p + (light - p) * (double(k) / 256);
        if (q.z >= kTop && std::abs(q.x) < kHalf && std::abs(q.y) < kHalf) v = 0.05f;
        if (q.z < kTop) break;  // above the block: nothing more to meet
      }
      for (int c = 0; c < 3; ++c) img.at(x, y, c) = v;
    }
  return img;
}

double psnr(const Image& a, const Image& b) {
  double se = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i) se += std::pow(a.pixels[i] - b.pixels[i], 2);
  return 10 * std::log10(double(a.pixels.size()) / std::max(se, 1e-20));
}

class DepthShadowsTest : public ::testing::Test {
 protected:
  void make(const fs::path& at, bool depth, int width = kW, int height = kH) {
    auto w = PackageWriter::begin(at, test_manifest(grid_positions(3, 0.1), width, height));
    ASSERT_TRUE(w.ok());
    const auto pos = grid_positions(3, 0.1);
    for (size_t i = 0; i < pos.size(); ++i)
      ASSERT_TRUE(w->add_image(int(i), scene(pos[i], width, height)).ok());
    if (depth) {
      Image d(width, height, 1);
      for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
          double v;
          surface(x, y, width, height, &v);
          d.pixels[size_t(y) * width + x] = float(v);
        }
      ASSERT_TRUE(w->set_depth(d).ok());
    }
    ASSERT_TRUE(w->commit().ok());
  }
  Expected<Image> render(const fs::path& at, const std::string& method, const glm::dvec3& p) {
    auto pkg = Package::open(at);
    if (!pkg) return pkg.error();
    RelightOptions o;
    o.method = *parse_method(method);
    o.ambient_t = 0;
    auto r = Relighter::create(*pkg, o);
    if (!r) return r.error();
    VirtualLight l;
    l.position = p;
    l.direction = {0, 0, 1};
    Image out;
    if (auto info = r->render(l, &out); !info) return info.error();
    return out;
  }
  TempDir dir_;
};

TEST_F(DepthShadowsTest, OneShadowWhereTheTruthHasIt) {
  make(dir_ / "p.vlight", true);
  for (glm::dvec3 q :
       {glm::dvec3(0.05, 0.0, 0), glm::dvec3(0.03, 0.06, 0), glm::dvec3(-0.04, -0.02, 0)}) {
    auto shadows = render(dir_ / "p.vlight", "depth-shadows", q);
    auto blend = render(dir_ / "p.vlight", "delaunay", q);
    ASSERT_TRUE(shadows.ok()) << shadows.message();
    ASSERT_TRUE(blend.ok());
    for (float v : shadows->pixels) ASSERT_TRUE(std::isfinite(v));
    const Image truth = scene(q);
    const double ps = psnr(*shadows, truth), pd = psnr(*blend, truth);
    std::printf("query (%.2f, %.2f): depth-shadows %.2f dB, delaunay %.2f dB (linear)\n", q.x, q.y,
                ps, pd);
    EXPECT_GT(ps, pd + 2.5);  // measured +51.7 (exact), +6.7 and +3.0 dB
  }
}

// Beyond 512 x 384 pixels the shadows are cast on a lattice (every third pixel at 1040 x 780)
// and each pixel takes its lattice cell's rule: the same single shadow.
TEST_F(DepthShadowsTest, OneShadowWhereTheTruthHasItOnALattice) {
  constexpr int w = 1040, h = 780;
  make(dir_ / "big.vlight", true, w, h);
  for (glm::dvec3 q : {glm::dvec3(0.05, 0.0, 0), glm::dvec3(0.03, 0.06, 0)}) {
    auto shadows = render(dir_ / "big.vlight", "depth-shadows", q);
    auto blend = render(dir_ / "big.vlight", "delaunay", q);
    ASSERT_TRUE(shadows.ok()) << shadows.message();
    ASSERT_TRUE(blend.ok());
    for (float v : shadows->pixels) ASSERT_TRUE(std::isfinite(v));
    const Image truth = scene(q, w, h);
    const double ps = psnr(*shadows, truth), pd = psnr(*blend, truth);
    std::printf("1040x780, query (%.2f, %.2f): depth-shadows %.2f dB, delaunay %.2f dB (linear)\n",
                q.x, q.y, ps, pd);
    EXPECT_GT(ps, pd + 4.0);  // measured +12.7 and +6.6 dB
  }
}

TEST_F(DepthShadowsTest, ExactAtACapturedLight) {
  make(dir_ / "p.vlight", true);
  auto p = Package::open(dir_ / "p.vlight");
  ASSERT_TRUE(p.ok());
  for (int i : {0, 4, 7}) {
    auto img = render(dir_ / "p.vlight", "depth-shadows", p->manifest().lights[size_t(i)].position);
    ASSERT_TRUE(img.ok());
    EXPECT_EQ(img->pixels, to_float(**p->image(i)).pixels) << i;
  }
}

TEST_F(DepthShadowsTest, APackageWithoutADepthMapIsRefused) {
  make(dir_ / "flat.vlight", false);
  auto img = render(dir_ / "flat.vlight", "depth-shadows", {0.05, 0.0, 0});
  ASSERT_FALSE(img.ok());
  EXPECT_NE(img.message().find("flat.vlight"), std::string::npos) << img.message();
  EXPECT_NE(img.message().find("depth"), std::string::npos) << img.message();
}

}  // namespace
}  // namespace vlight::test
