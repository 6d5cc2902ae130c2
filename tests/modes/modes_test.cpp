// The geometry-based modes against an analytic case: a sphere of radius r in front of a plane,
// under a point light on the line through its centre perpendicular to the plane, casts a disc of
// known centre and radius R = d * tan(asin(r / D)) (d: light to plane, D: light to sphere centre).
// RV rigid (a measured mesh), RV non-rigid (a filmed dark disc), a virtual object of the world,
// and VR (the projector's frame, and the room it lights) must all give that disc.
#include "vlight/modes/modes.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "test_support.h"
#include "vlight/lightfield/compositor.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
using namespace vlight::modes;

constexpr double kR = 0.1;                     // sphere radius, m
const glm::dvec3 kLightOnAxis{0.0, 0.0, 0.5};  // light; the sphere 1 m further, the plane at z = 2
constexpr double kPlaneZ = 2.0;
constexpr int kView = 320;  // view pixels per side, fov 40 degrees

capture::Scene plane_world(bool with_virtual_sphere = false, glm::dvec3 sphere_at = {0, 0, 1.5}) {
  capture::Scene s;
  s.camera = Camera::from_fov(kView, kView, 40.0);
  s.light_intensity = 4.0;
  capture::Material m;
  m.name = "white";
  s.materials.push_back(m);
  capture::Shape plane;
  plane.kind = capture::Shape::Kind::kPlane;
  plane.center = {0, 0, kPlaneZ};
  plane.normal = {0, 0, -1};
  plane.u_axis = {1, 0, 0};
  plane.size = {2, 2, 1};
  s.shapes.push_back(plane);
  if (with_virtual_sphere) {
    capture::Shape sphere;
    sphere.kind = capture::Shape::Kind::kSphere;
    sphere.center = sphere_at;
    sphere.radius = kR;
    s.shapes.push_back(sphere);
  }
  return s;
}

VirtualLight light_at(glm::dvec3 p, double cone = 30.0) {
  VirtualLight l;
  l.position = p;
  l.direction = {0, 0, 1};
  l.cone_half_angle_deg = cone;
  return l;
}

// The shadow disc in the view: pixels with M < 0.5, as an equivalent radius and a centroid.
struct Disc {
  double radius_px = 0, cx = 0, cy = 0;
};
Disc measure(const float* M, int w, int h) {
  double n = 0, sx = 0, sy = 0;
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (M[size_t(y) * w + x] < 0.5f) n += 1, sx += x + 0.5, sy += y + 0.5;
  return {std::sqrt(n / M_PI), n ? sx / n : 0, n ? sy / n : 0};
}

// The expected disc in view pixels for a light at `p` with the sphere 1 m beyond it on the axis.
Disc expected(const Camera& view, glm::dvec3 p) {
  const double R = (kPlaneZ - p.z) * std::tan(std::asin(kR / 1.0));
  return {view.fx * R / kPlaneZ, view.cx + view.fx * p.x / kPlaneZ,
          view.cy + view.fy * p.y / kPlaneZ};
}

class ModesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    write_sphere_obj(dir_ / "sphere.obj", kR);
    auto o = RealObject::load(dir_ / "sphere.obj");
    ASSERT_TRUE(o.ok()) << o.message();
    object_ = std::make_unique<RealObject>(std::move(*o));
    auto w = World::create(plane_world(), 0.05);
    ASSERT_TRUE(w.ok()) << w.message();
    world_ = std::make_unique<World>(std::move(*w));
  }
  TempDir dir_;
  std::unique_ptr<RealObject> object_;
  std::unique_ptr<World> world_;
};

TEST_F(ModesTest, RigidSphereCastsTheAnalyticDisc) {
  EXPECT_TRUE(world_->planes_only());
  ShadowOptions opt;
  opt.shadow_size = 1024;
  for (glm::dvec3 p : {kLightOnAxis, glm::dvec3(0.1, 0.05, 0.5)}) {
    const VirtualLight light = light_at(p);
    ObjectPose pose;
    pose.position = p + glm::dvec3(0, 0, 1.0);
    pose.rotation_deg = {20, 40, 0};  // a sphere: any rotation casts the same disc
    const ShadowImage Ml = rigid_shadow(*world_, *object_, pose, light, opt);
    FrameLayers L = compose(*world_, light, Ml, 0.25);
    const Disc d = measure(L.M.pixels.data(), kView, kView), e = expected(world_->viewpoint(), p);
    EXPECT_NEAR(d.radius_px, e.radius_px, 0.75) << p.x;
    EXPECT_NEAR(d.cx, e.cx, 0.5);
    EXPECT_NEAR(d.cy, e.cy, 0.5);
    std::printf(
        "[ rigid ] disc radius %.2f px (analytic %.2f), centre (%.2f, %.2f) vs (%.2f, %.2f)\n",
        d.radius_px, e.radius_px, d.cx, d.cy, e.cx, e.cy);
    // Eq. 1 in the shadow: only the ambient term; lit outside. No NaN anywhere.
    const size_t centre = size_t(std::lround(e.cy)) * kView + size_t(std::lround(e.cx));
    EXPECT_NEAR(L.I.pixels[3 * centre], 0.25 * L.A.pixels[3 * centre], 1e-6);
    for (float v : L.I.pixels) ASSERT_TRUE(std::isfinite(v));
  }
}

// The paper's non-rigid case: the light's camera films a dark disc (the hand) on a bright
// screen; Eq. 2 and the projection give the same disc as the measured sphere.
TEST_F(ModesTest, FilmedDarkDiscGivesTheSameDisc) {
  Camera cam = Camera::from_fov(256, 256, 60.0);
  const double rho = cam.fx * std::tan(std::asin(kR));  // the sphere's image radius from the light
  Image frame(256, 256, 3, 0.9f);
  for (int y = 0; y < 256; ++y)
    for (int x = 0; x < 256; ++x)
      if (std::hypot(x + 0.5 - cam.cx, y + 0.5 - cam.cy) < rho)
        for (int c = 0; c < 3; ++c) frame.at(x, y, c) = 0.05f;
  EXPECT_NEAR(dark_fraction(frame, 0.2f), M_PI * rho * rho / (256.0 * 256), 0.002);
  ShadowOptions opt;
  const VirtualLight light = light_at(kLightOnAxis);
  const ShadowImage Ml = filmed_shadow(*world_, cam, light, frame, opt);
  FrameLayers L = compose(*world_, light, Ml, 0.25);
  const Disc d = measure(L.M.pixels.data(), kView, kView),
             e = expected(world_->viewpoint(), kLightOnAxis);
  EXPECT_NEAR(d.radius_px, e.radius_px, 1.0);
  EXPECT_NEAR(d.cx, e.cx, 0.5);
  EXPECT_NEAR(d.cy, e.cy, 0.5);
  std::printf("[ filmed ] disc radius %.2f px (analytic %.2f)\n", d.radius_px, e.radius_px);
}

// A virtual object of the world casts its shadow through the same Ml: the same disc.
TEST_F(ModesTest, VirtualObjectsShadowLikeRealOnes) {
  auto w = World::create(plane_world(true), 0.05);
  ASSERT_TRUE(w.ok()) << w.message();
  EXPECT_FALSE(w->planes_only());
  ShadowOptions opt;
  opt.shadow_size = 1024;
  const VirtualLight light = light_at(kLightOnAxis);
  ObjectPose away;
  away.position = {5, 5, -5};  // the real object is elsewhere
  const ShadowImage Ml = rigid_shadow(*w, *object_, away, light, opt);
  FrameLayers L = compose(*w, light, Ml, 0.25);
  // The virtual sphere hides the disc's middle from the view: measure the shadow on the plane only.
  std::vector<float> M = L.M.pixels;
  const WorldPoints& pts = w->points();
  for (size_t p = 0; p < M.size(); ++p)
    if (pts.valid[p] && std::abs(pts.position[p].z - kPlaneZ) > 1e-3)
      M[p] = 0.0f;  // count sphere pixels as shadow
  const Disc d = measure(M.data(), kView, kView), e = expected(w->viewpoint(), kLightOnAxis);
  EXPECT_NEAR(d.radius_px, e.radius_px, 0.75);
  // The sphere itself is lit where it faces the light: its own depth does not shadow it.
  const size_t centre = size_t(kView / 2) * kView + kView / 2;
  EXPECT_GT(L.M.pixels[centre], 0.99f);
}

// The planes-only (homography) path agrees with the ray-traced one on a planar world.
TEST_F(ModesTest, PlanesOnlyPathAgreesWithRayTracing) {
  auto traced = World::create(plane_world(), 0.05, /*ray_traced=*/true);
  ASSERT_TRUE(traced.ok()) << traced.message();
  EXPECT_FALSE(traced->planes_only());
  ShadowOptions opt;
  opt.shadow_size = 512;
  const VirtualLight light = light_at({0.1, 0.05, 0.5}, 25.0);
  ObjectPose pose;
  pose.position = {0.1, 0.05, 1.5};
  FrameLayers a = compose(*world_, light, rigid_shadow(*world_, *object_, pose, light, opt), 0.25);
  FrameLayers b = compose(*traced, light, rigid_shadow(*traced, *object_, pose, light, opt), 0.25);
  double worst_s = 0, worst_m = 0, sum_m = 0;
  for (size_t i = 0; i < a.S.pixels.size(); ++i)
    worst_s = std::max(worst_s, double(std::abs(a.S.pixels[i] - b.S.pixels[i])));
  for (size_t i = 0; i < a.M.pixels.size(); ++i) {
    const double d = std::abs(a.M.pixels[i] - b.M.pixels[i]);
    worst_m = std::max(worst_m, d);
    sum_m += d;
  }
  EXPECT_LT(worst_s, 1e-4);
  EXPECT_LT(sum_m / a.M.pixels.size(),
            1e-4);  // a float hit point can move a bilinear tap at the edge
  EXPECT_LT(worst_m, 0.05);
  std::printf("[ planes vs ray traced ] S max %.2g, M max %.2g mean %.2g\n", worst_s, worst_m,
              sum_m / a.M.pixels.size());
}

// VR: the projector's frame is dark on the virtual object's silhouette, lit in the cone, dark
// outside it; the room it lights shows the same disc.
TEST_F(ModesTest, ProjectorFrameAndTheRoomItLights) {
  std::ofstream(dir_ / "proj.json") << R"({"width": 256, "height": 256, "fov_y_deg": 60,
      "position": [0, 0, 0.5], "direction": [0, 0, 1], "cone_deg": 25})";
  auto pr = read_projector(dir_ / "proj.json");
  ASSERT_TRUE(pr.ok()) << pr.message();
  ObjectPose pose;
  pose.position = {0, 0, 1.5};
  for (double soft : {0.0, 8.0}) {
    const Image frame = projector_frame(*pr, *object_, pose, soft);
    ASSERT_EQ(frame.width, 256);
    EXPECT_EQ(frame.at(128, 128, 0), 0.0f);       // on the silhouette
    EXPECT_EQ(frame.at(128, 128 + 60, 0), 1.0f);  // inside the cone, off the object
    EXPECT_EQ(frame.at(2, 2, 0), 0.0f);           // outside the cone
    double dark = 0;
    for (int y = 0; y < 256; ++y)
      for (int x = 0; x < 256; ++x)
        if (std::hypot(x + 0.5 - 128, y + 0.5 - 128) < 60 && frame.at(x, y, 0) < 0.5f) dark += 1;
    const double rho = pr->camera.fx * std::tan(std::asin(kR));
    EXPECT_NEAR(std::sqrt(dark / M_PI), rho, 0.75) << soft;
    if (soft > 0) {
      int between = 0;
      for (int x = 128; x < 200; ++x)
        between += frame.at(x, 128, 0) > 0.05f && frame.at(x, 128, 0) < 0.95f;
      EXPECT_GE(between, 4);  // a soft edge
    } else {
      FrameLayers L = simulate_projection(*world_, *pr, frame, 0.25);
      // The frame is dark outside its cone too: measure within the lit footprint.
      std::vector<float> M = L.M.pixels;
      for (int y = 0; y < kView; ++y)
        for (int x = 0; x < kView; ++x)
          if (std::hypot(x + 0.5 - kView / 2, y + 0.5 - kView / 2) > 100)
            M[size_t(y) * kView + x] = 1.0f;
      const Disc d = measure(M.data(), kView, kView),
                 e = expected(world_->viewpoint(), kLightOnAxis);
      EXPECT_NEAR(d.radius_px, e.radius_px, 1.0);
      EXPECT_NEAR(d.cx, e.cx, 0.5);
      for (float v : L.I.pixels) ASSERT_TRUE(std::isfinite(v));
    }
  }
}

// Eq. 2 at its breakpoints, through the shadow image of a filmed frame.
TEST(ShadowFromFrame, Eq2AtItsBreakpoints) {
  Camera cam = Camera::from_fov(4, 1, 40.0);
  Image frame(4, 1, 3);
  const float l[4] = {0.1f, 0.2f, 0.3f, 0.4f};  // below t1, t1, midway, t2
  for (int x = 0; x < 4; ++x)
    for (int c = 0; c < 3; ++c) frame.at(x, 0, c) = l[x];
  const ShadowImage s = shadow_from_frame(cam, frame, 0.2f, 0.4f, 0.3f);
  EXPECT_FLOAT_EQ(s.factor[0], 0.3f);
  EXPECT_FLOAT_EQ(s.factor[1], 0.3f);
  EXPECT_NEAR(s.factor[2], 0.65f, 1e-6);
  EXPECT_FLOAT_EQ(s.factor[3], 1.0f);
  EXPECT_EQ(s.depth[0], 0.0f);  // in front of everything
  EXPECT_TRUE(std::isinf(s.depth[3]));
}

TEST(ModesErrors, ClearMessages) {
  TempDir dir;
  auto nan_pose =
      parse_object_poses("px,py,pz,rx,ry,rz\n0,0,1,0,0,0\n0,nan,1,0,0,0\n", "poses.csv");
  ASSERT_FALSE(nan_pose.ok());
  EXPECT_EQ(nan_pose.message(), "poses.csv:3: py: not a finite number within 1e6 ('nan')");
  auto nan_first = parse_object_poses("nan,0,1,0,0,0\n", "first.csv");  // not taken for a header
  ASSERT_FALSE(nan_first.ok());
  EXPECT_NE(nan_first.message().find("first.csv:1: px"), std::string::npos) << nan_first.message();
  EXPECT_FALSE(parse_object_poses("1,2,3\n", "p.csv").ok());
  std::ofstream(dir / "bad.obj") << "v 0 0 0\nf 1 2 3\n";
  auto bad = RealObject::load(dir / "bad.obj");
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("bad.obj"), std::string::npos) << bad.message();
  EXPECT_FALSE(RealObject::load(dir / "missing.obj").ok());
  std::filesystem::create_directories(dir / "empty");
  auto frames = FrameSource::open((dir / "empty").string(), 64, 64);
  ASSERT_FALSE(frames.ok());
  EXPECT_NE(frames.message().find("no frames"), std::string::npos) << frames.message();
  EXPECT_FALSE(FrameSource::open((dir / "nothing").string(), 64, 64).ok());
  auto proj = parse_projector(
      R"({"width": 64, "height": 64, "fov_y_deg": 60, "position": [0, 0, 0]})", "p.json");
  ASSERT_FALSE(proj.ok());
  EXPECT_EQ(proj.message(), "p.json: direction: missing");
  EXPECT_FALSE(
      parse_intrinsics(R"({"width": 64, "height": 64, "fx": -1, "fy": 1})", "c.json").ok());
  ShadowOptions o;
  o.t1 = 0.5f;
  o.t2 = 0.4f;
  EXPECT_FALSE(o.check().ok());
  EXPECT_TRUE(ShadowOptions{}.check().ok());
}

TEST(ModesFrames, FolderFramesInNameOrderAndSizeChecked) {
  TempDir dir;
  for (int i : {2, 1}) {
    std::vector<uint8_t> px(16 * 8 * 3, uint8_t(100 * i));
    ASSERT_TRUE(write_png8(dir / ("f" + std::to_string(i) + ".png"), 16, 8, 3, px).ok());
  }
  auto src = FrameSource::open(dir.path().string(), 16, 8);
  ASSERT_TRUE(src.ok()) << src.message();
  EXPECT_EQ(src->count(), 2);
  Image f;
  ASSERT_TRUE(*src->next(&f));
  EXPECT_NEAR(f.at(0, 0, 0), 100 / 255.0, 1e-3);
  ASSERT_TRUE(*src->next(&f));
  EXPECT_NEAR(f.at(0, 0, 0), 200 / 255.0, 1e-3);
  EXPECT_FALSE(*src->next(&f));
  auto wrong = FrameSource::open(dir.path().string(), 32, 8);
  ASSERT_TRUE(wrong.ok());
  auto r = wrong->next(&f);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("f1.png"), std::string::npos) << r.message();
}

}  // namespace
}  // namespace vlight::test
