#include "vlight/lightfield/spot.h"

#include <gtest/gtest.h>

#include <cmath>

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

VirtualLight spot(glm::dvec3 p, glm::dvec3 d, double cone, double falloff = 0.2) {
  VirtualLight l;
  l.position = p;
  l.direction = d;
  l.cone_half_angle_deg = cone;
  l.falloff = falloff;
  return l;
}

// Lit pixels of the mask (K > 0.5).
int lit_pixels(const Camera& c, const LightDomain& d, const VirtualLight& l) {
  std::vector<float> k(size_t(c.width) * c.height);
  spot_mask(c, d, l, k.data());
  int n = 0;
  for (float v : k) {
    EXPECT_TRUE(v >= 0.0f && v <= 1.0f);
    n += v > 0.5f;
  }
  return n;
}

TEST(Spot, ProfileInsideEdgeOutside) {
  VirtualLight l = spot({0, 0, 0}, {0, 0, 1}, 20.0, 0.5);
  EXPECT_EQ(spot_factor(l, {0, 0, 1}), 1.0);
  EXPECT_EQ(spot_factor(l, {std::tan(9.9 * M_PI / 180), 0, 1}), 1.0);  // inside the inner cone
  double mid = spot_factor(l, {std::tan(15.0 * M_PI / 180), 0, 1});
  EXPECT_GT(mid, 0.2);
  EXPECT_LT(mid, 0.8);
  EXPECT_EQ(spot_factor(l, {std::tan(20.1 * M_PI / 180), 0, 1}), 0.0);
  EXPECT_EQ(spot_factor(l, {0, 0, -1}), 0.0);
  VirtualLight omni;
  EXPECT_EQ(spot_factor(omni, {5, 5, -5}), 1.0);
  VirtualLight hard = spot({0, 0, 0}, {0, 0, 1}, 20.0, 0.0);
  EXPECT_EQ(spot_factor(hard, {std::tan(19.9 * M_PI / 180), 0, 1}), 1.0);
}

// Paper Sect. 5.3: a smaller area lit as the light approaches the object, a larger one as it
// moves away.
TEST(Spot, FootprintShrinksAsTheLightApproaches) {
  Camera cam = Camera::from_fov(160, 120, 30.0);
  LightDomain d;  // proxy plane Z = 1.8
  int prev = 1 << 30;
  for (double z : {0.2, 0.6, 1.0, 1.4}) {
    VirtualLight l = spot({0, 0, z}, {0, 0, 1}, 10.0);
    int n = lit_pixels(cam, d, l);
    EXPECT_LT(n, prev) << z;
    prev = n;
    // Area matches the analytic disc: radius (1.8 - z) tan(cone) seen through the pinhole.
    // K = 0.5 where cos(angle) is midway between the inner and outer cone's cosines.
    const double c_half = 0.5 * (std::cos(10.0 * M_PI / 180) + std::cos(8.0 * M_PI / 180));
    double r_px = cam.fx * (1.8 - z) * std::tan(std::acos(c_half)) / 1.8;
    EXPECT_NEAR(n, M_PI * r_px * r_px, 0.03 * M_PI * r_px * r_px + 2 * M_PI * r_px) << z;
  }
  EXPECT_NEAR(footprint_radius_m(d, spot({0, 0, 0.8}, {0, 0, 1}, 45.0)), 1.0, 1e-12);
}

TEST(Spot, MaskAgreesWithThePointwiseProfile) {
  // 61 wide: the vector loop and its scalar tail both run.
  const int W = 61, H = 48;
  Camera cam = Camera::from_fov(W, H, 25.0);
  LightDomain d;
  VirtualLight l = spot({0.1, -0.05, 0.7}, {-0.05, 0.05, 1.0}, 12.0, 0.3);
  std::vector<float> k(W * H);
  spot_mask(cam, d, l, k.data());
  int partial = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      glm::dvec3 dir = cam.ray_direction_rig(x + 0.5, y + 0.5);
      glm::dvec3 X = dir * (1.8 / dir.z);
      const double expect = spot_factor(l, X);
      ASSERT_NEAR(k[y * W + x], expect, 2e-3) << x << "," << y;
      partial += expect > 0.05 && expect < 0.95;
    }
  EXPECT_GT(partial, 10);  // the soft edge crosses the image, so the comparison has teeth
  // Rows computed separately equal the whole mask.
  std::vector<float> rows(W * 5);
  spot_mask_rows(cam, d, l, 20, 25, rows.data());
  for (int i = 0; i < W * 5; ++i) EXPECT_EQ(rows[i], k[20 * W + i]);
}

TEST(Spot, OmnidirectionalMaskIsOne) {
  Camera cam = Camera::from_fov(8, 8, 25.0);
  std::vector<float> k(64, 0.0f);
  spot_mask(cam, LightDomain{}, VirtualLight{}, k.data());
  for (float v : k) EXPECT_EQ(v, 1.0f);
}

}  // namespace
}  // namespace vlight::test
