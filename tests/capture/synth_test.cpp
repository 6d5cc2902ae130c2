// The synthetic renderer against closed-form radiance: a plane facing a point light, the
// inverse-square law, hard shadows, the spot cone, the glossy lobe, spheres and OBJ meshes.
#include "vlight/capture/synth.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "test_support.h"
#include "vlight/lightfield/spot.h"

namespace vlight::capture {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kSize = 63;  // odd: the centre pixel's centre is on the optical axis
constexpr int kMid = kSize / 2;

Scene plane_scene(double distance_m, double fov_y_deg = 20.0, glm::dvec3 albedo = glm::dvec3(0.5)) {
  Scene s;
  s.camera = lightfield::Camera::from_fov(kSize, kSize, fov_y_deg);
  s.light_intensity = 10.0;
  s.materials.push_back({"grey", albedo, glm::dvec3(0.0), 50.0});
  Shape plane;
  plane.kind = Shape::Kind::kPlane;
  plane.center = {0, 0, distance_m};
  plane.normal = {0, 0, -1};
  plane.u_axis = {1, 0, 0};
  plane.size = {50, 50, 0};
  s.shapes.push_back(plane);
  return s;
}

lightfield::VirtualLight point_light(glm::dvec3 p) {
  lightfield::VirtualLight l;
  l.position = p;
  return l;
}

SynthRenderer make(const Scene& s) {
  auto r = SynthRenderer::create(s);
  EXPECT_TRUE(r.ok()) << r.message();
  return std::move(r).value();
}

bool all_finite_nonnegative(const lightfield::Image& im) {
  for (float v : im.pixels)
    if (!std::isfinite(v) || v < 0.0f) return false;
  return true;
}

TEST(Synth, PlaneFacingALightMatchesTheClosedForm) {
  const SynthRenderer r = make(plane_scene(2.0));
  const auto im = r.render(point_light({0, 0, 0}));
  ASSERT_EQ(im.width, kSize);
  ASSERT_EQ(im.channels, 3);
  const double expected = 0.5 * 10.0 / (kPi * 2.0 * 2.0);
  for (int c = 0; c < 3; ++c) EXPECT_NEAR(im.at(kMid, kMid, c), expected, 0.01 * expected);
  // Off-axis pixels are dimmer (cosine and distance).
  EXPECT_LT(im.at(0, kMid, 0), im.at(kMid, kMid, 0));
  EXPECT_TRUE(all_finite_nonnegative(im));
}

TEST(Synth, InverseSquareAndColour) {
  const SynthRenderer r = make(plane_scene(2.0));
  const float near = r.render(point_light({0, 0, 0})).at(kMid, kMid, 0);
  const float far = r.render(point_light({0, 0, -2})).at(kMid, kMid, 0);  // twice as far
  EXPECT_NEAR(far / near, 0.25, 0.0025);
  lightfield::VirtualLight tinted = point_light({0, 0, 0});
  tinted.intensity = {1.0, 0.5, 0.25};
  const auto im = r.render(tinted);
  EXPECT_NEAR(im.at(kMid, kMid, 1) / im.at(kMid, kMid, 0), 0.5, 1e-6);
  EXPECT_NEAR(im.at(kMid, kMid, 2) / im.at(kMid, kMid, 0), 0.25, 1e-6);
}

TEST(Synth, OccluderCastsAHardShadow) {
  Scene s = plane_scene(2.0);
  const auto light = point_light({0.5, 0, 0});
  const float lit = make(s).render(light).at(kMid, kMid, 0);
  EXPECT_GT(lit, 0.0f);
  Shape box;  // on the segment from the plane's centre (0, 0, 2) to the light, out of view
  box.kind = Shape::Kind::kBox;
  box.center = {0.25, 0, 1};
  box.size = {0.05, 0.05, 0.05};
  s.shapes.push_back(box);
  const auto im = make(s).render(light);
  EXPECT_EQ(im.at(kMid, kMid, 0), 0.0f);
  EXPECT_GT(im.at(0, 0, 0), 0.0f);  // a corner of the plane stays lit
}

TEST(Synth, SpotConeCutsTheLight) {
  const SynthRenderer r = make(plane_scene(2.0, 40.0));
  const auto omni = r.render(point_light({0, 0, 0}));
  lightfield::VirtualLight spot = point_light({0, 0, 0});
  spot.direction = {0, 0, 1};
  spot.cone_half_angle_deg = 10.0;
  const auto cone = r.render(spot);
  EXPECT_NEAR(cone.at(kMid, kMid, 0), omni.at(kMid, kMid, 0), 1e-6);  // inside: unchanged
  // Pixel column 0 sees the plane about 19.7 degrees off axis: outside the cone.
  EXPECT_GT(omni.at(0, kMid, 0), 0.0f);
  EXPECT_EQ(cone.at(0, kMid, 0), 0.0f);
  // Every pixel agrees with lightfield's spot model at its hit point (same profile).
  const auto& cam = r.camera();
  for (int x = 0; x < kSize; x += 4) {
    const glm::dvec3 d = cam.ray_direction_rig(x + 0.5, kMid + 0.5);
    const glm::dvec3 p = d * (2.0 / d.z);
    const double k = lightfield::spot_factor(spot, p);
    EXPECT_NEAR(cone.at(x, kMid, 0), k * omni.at(x, kMid, 0), 1e-5 + 1e-4 * omni.at(x, kMid, 0))
        << x;
  }
  spot.direction = {0, 0, -1};  // pointing away: lights nothing
  for (float v : r.render(spot).pixels) ASSERT_EQ(v, 0.0f);
}

TEST(Synth, GlossyLobePeaksAtTheMirrorDirection) {
  Scene s = plane_scene(2.0);
  s.materials[0].specular = glm::dvec3(0.5);
  s.materials[0].shininess = 60.0;
  const auto im = make(s).render(point_light({0, 0, 0}));
  const double brdf = 0.5 / kPi + 0.5 * (60.0 + 8.0) / (8.0 * kPi);  // n.h = 1 at the centre
  const double expected = 10.0 * brdf / 4.0;
  EXPECT_NEAR(im.at(kMid, kMid, 0), expected, 0.01 * expected);
}

TEST(Synth, SphereNormalsAndStratifiedSamples) {
  Scene s = plane_scene(3.0);
  s.samples_per_pixel = 4;
  Shape sphere;
  sphere.kind = Shape::Kind::kSphere;
  sphere.center = {0, 0, 2};
  sphere.radius = 0.5;
  s.shapes.push_back(sphere);
  const SynthRenderer r = make(s);
  EXPECT_EQ(r.rays_traced(), uint64_t(kSize) * kSize * 4);  // primary rays
  const auto im = r.render(point_light({0, 0, 0}));
  const double expected = 0.5 * 10.0 / (kPi * 1.5 * 1.5);  // front of the sphere, z = 1.5
  EXPECT_NEAR(im.at(kMid, kMid, 0), expected, 0.01 * expected);
  EXPECT_GT(r.rays_traced(), uint64_t(kSize) * kSize * 4);  // plus shadow rays
  EXPECT_TRUE(all_finite_nonnegative(im));
}

TEST(Synth, RayCountIsPrimaryPlusShadow) {
  const SynthRenderer r = make(plane_scene(2.0));
  const uint64_t n = uint64_t(kSize) * kSize;
  EXPECT_EQ(r.rays_traced(), n);
  (void)r.render(point_light({0, 0, 0}));  // every sample faces the light: one shadow ray each
  EXPECT_EQ(r.rays_traced(), 2 * n);
}

TEST(Synth, AmbientIsAlbedoTimesLevel) {
  Scene s = plane_scene(2.0, 20.0, {0.2, 0.4, 0.6});
  s.shapes[0].size = {0.1, 0.1, 0};  // small: the corners miss
  const SynthRenderer r = make(s);
  const auto im = r.render_ambient(0.5);
  EXPECT_NEAR(im.at(kMid, kMid, 0), 0.1, 1e-6);
  EXPECT_NEAR(im.at(kMid, kMid, 2), 0.3, 1e-6);
  EXPECT_EQ(im.at(0, 0, 0), 0.0f);
  EXPECT_TRUE(all_finite_nonnegative(r.render_ambient(std::nan(""))));
}

TEST(Synth, MeshFromObj) {
  test::TempDir dir;
  std::ofstream(dir / "quad.obj") << "v -1 -1 0\nv 1 -1 0\nv 1 1 0\nv -1 1 0\n"
                                     "vn 0 0 -1\nf 1//1 2//1 3//1 4//1\n";
  const std::string json = R"({"format": "vlight.scene", "version": 1,
    "camera": {"width": 63, "height": 63, "fov_y_deg": 20}, "light_intensity": 10,
    "materials": [{"name": "m", "albedo": 0.5}],
    "shapes": [{"type": "mesh", "material": "m", "file": "quad.obj", "translation": [0, 0, 2],
                "scale": 2, "rotation_deg": [0, 0, 30]}]})";
  std::ofstream(dir / "scene.json") << json;
  auto scene = load_scene(dir / "scene.json");
  ASSERT_TRUE(scene.ok()) << scene.message();
  const SynthRenderer r = make(*scene);
  const auto im = r.render(point_light({0, 0, 0}));
  const double expected = 0.5 * 10.0 / (kPi * 4.0);
  EXPECT_NEAR(im.at(kMid, kMid, 0), expected, 0.01 * expected);

  std::filesystem::remove(dir / "quad.obj");
  auto missing = SynthRenderer::create(*scene);
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.message().find("shapes[0].file"), std::string::npos) << missing.message();
  EXPECT_NE(missing.message().find("quad.obj"), std::string::npos) << missing.message();
}

TEST(Synth, NeverNaN) {
  Scene s = plane_scene(2.0);
  Shape sphere;
  sphere.kind = Shape::Kind::kSphere;
  sphere.center = {0.2, 0, 1.5};
  sphere.radius = 0.2;
  s.shapes.push_back(sphere);
  const SynthRenderer r = make(s);
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  lightfield::VirtualLight cases[] = {
      point_light({0, 0, 2}),         // on the plane
      point_light({0, 0, 2 - 1e-9}),  // a hair in front of it
      point_light({0.2, 0, 1.5}),     // inside the sphere
      point_light({nan, 0, 0}),      point_light({0, inf, 0}), point_light({0, 0, 1e30}),
  };
  for (auto& l : cases) EXPECT_TRUE(all_finite_nonnegative(r.render(l)));
  lightfield::VirtualLight odd = point_light({0, 0, 0});
  odd.direction = {0, 0, 0};
  odd.cone_half_angle_deg = 20.0;
  EXPECT_TRUE(all_finite_nonnegative(r.render(odd)));
  odd.direction = {0, 0, 1};
  odd.intensity = {nan, -1, inf};
  EXPECT_TRUE(all_finite_nonnegative(r.render(odd)));
}

TEST(Synth, SampleSceneIsExposedSensibly) {
  const SynthRenderer r = make(sample_scene(80, 60));
  const auto im = r.render(point_light({0, 0, 0}));
  ASSERT_TRUE(all_finite_nonnegative(im));
  double sum = 0.0;
  int hit = 0;
  const auto amb = r.render_ambient(1.0);
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      sum += im.at(x, y, 1);
      hit += amb.at(x, y, 1) > 0;
    }
  EXPECT_EQ(hit, 80 * 60);  // floor and wall fill the frame
  const double mean = sum / (80 * 60);
  EXPECT_GT(mean, 0.1);
  EXPECT_LT(mean, 0.9);
  // Lit from the upper right corner of the grid, the overhang shadows part of the object.
  const auto side = r.render(point_light({0.63, -0.63, 0}));
  int shadowed = 0;
  for (int y = 0; y < side.height; ++y)
    for (int x = 0; x < side.width; ++x) shadowed += side.at(x, y, 1) == 0.0f;
  EXPECT_GT(shadowed, 20);
}

}  // namespace
}  // namespace vlight::capture
