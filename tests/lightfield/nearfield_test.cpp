// nearfield: exact at captured lights on the plane; per-pixel weights that follow each pixel's
// own line to the light with the inverse-square ratio; the lattice blend against a direct
// per-pixel blend (vectorised and portable: this suite runs under both); the failure cases.
// Also rbf, the smooth whole-image method.
#include "vlight/lightfield/nearfield.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "lightfield_fixtures.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

class Nearfield : public ::testing::Test {
 protected:
  // 84 x 44 pixels: lattice cells of 16 (nearfield_lattice_px) with a partial last column (4 px)
  // and row (12 px).
  void SetUp() override {
    images_ = write_test_package(dir_ / "n.vlight", grid_positions(5, 0.1), 84, 44, true);
    auto p = Package::open(dir_ / "n.vlight");
    ASSERT_TRUE(p.ok()) << p.message();
    pkg_ = std::make_unique<Package>(std::move(*p));
  }
  Relighter make(const std::string& method, double t = 0.0) {
    RelightOptions o;
    o.method = *parse_method(method);
    o.ambient_t = t;
    auto r = Relighter::create(*pkg_, o);
    EXPECT_TRUE(r.ok()) << r.message();
    return std::move(*r);
  }
  VirtualLight towards_object(glm::dvec3 p, std::optional<double> cone = {}) const {
    VirtualLight l;
    l.position = p;
    l.direction = pkg_->manifest().domain.object_center - p;
    l.cone_half_angle_deg = cone;
    return l;
  }
  TempDir dir_;
  std::vector<Image> images_;
  std::unique_ptr<Package> pkg_;
};

TEST_F(Nearfield, ReproducesTheCapturedImageAtACapturedLight) {
  Relighter r = make("nearfield");
  Image out;
  for (int i : {0, 7, 12, 24}) {
    ASSERT_TRUE(r.render(towards_object(pkg_->manifest().lights[i].position), &out).ok());
    auto img = pkg_->image(i);
    for (size_t j = 0; j < out.size(); ++j)
      ASSERT_NEAR(out.pixels[j], half_to_float((*img)->pixels[j]), 1e-5)
          << "light " << i << " at " << j;
  }
}

TEST_F(Nearfield, EachPixelFollowsItsOwnLineToTheLight) {
  const Manifest& m = pkg_->manifest();
  auto grid = LightGrid::build(m.domain, m.lights);
  ASSERT_TRUE(grid.ok());
  auto delaunay = make_interpolant(*grid, *parse_method("delaunay"));
  NearfieldSelector nf(*grid, *delaunay, m.camera);
  const VirtualLight light = towards_object({0.03, -0.04, 0.7});
  nf.prepare(light, grid->query(light), std::vector<glm::dvec3>(grid->size(), glm::dvec3(1.0)));
  EXPECT_FALSE(nf.used_samples().empty());
  // At a lattice node (pixel 32, 32) the weights are exactly that pixel's: delaunay around the
  // point where the line from X through P meets the plane, times |Q - X|^2 / |P - X|^2.
  const glm::dvec3 C = m.camera.center_rig(), ray = m.camera.ray_direction_rig(32.5, 32.5);
  const glm::dvec3 X = C + ray * ((m.domain.object_center.z - C.z) / ray.z);
  const double s = (0.0 - X.z) / (light.position.z - X.z);
  const glm::dvec3 Q = X + s * (light.position - X);
  const double ratio = glm::dot(Q - X, Q - X) / glm::dot(light.position - X, light.position - X);
  VirtualLight on_plane;
  on_plane.position = Q;
  Weights expect;
  delaunay->weights(grid->query(on_plane), &expect);
  auto got = nf.weights_at(32, 32);
  double sum = 0;
  for (const auto& [smp, w] : got) {
    sum += w;
    double e = 0;
    for (const Weight& x : expect)
      if (x.sample == smp) e = x.weight * ratio;
    EXPECT_NEAR(w, e, 1e-5) << "sample " << smp;
  }
  EXPECT_NEAR(sum, ratio, 1e-5);
  EXPECT_GT(ratio, 1.0);  // the flashlight is nearer the object than the captured lights: brighter
}

TEST_F(Nearfield, LatticeBlendEqualsTheDirectPerPixelBlend) {
  Relighter r = make("nearfield");
  Image out;
  const VirtualLight light = towards_object({-0.05, 0.06, 0.5});
  auto info = r.render(light, &out);
  ASSERT_TRUE(info.ok());
  // The same weights, interpolated and applied pixel by pixel.
  const Manifest& m = pkg_->manifest();
  auto grid = LightGrid::build(m.domain, m.lights);
  auto delaunay = make_interpolant(*grid, *parse_method("delaunay"));
  NearfieldSelector nf(*grid, *delaunay, m.camera);
  nf.prepare(light, grid->query(light), std::vector<glm::dvec3>(grid->size(), glm::dvec3(1.0)));
  for (int y = 0; y < m.camera.height; y += 3)
    for (int x = 0; x < m.camera.width; ++x)
      for (int c = 0; c < 3; ++c) {
        double e = 0;
        for (const auto& [smp, w] : nf.weights_at(x, y))
          e += w *
               half_to_float((*pkg_->image(smp))->pixels[(size_t(y) * m.camera.width + x) * 3 + c]);
        ASSERT_NEAR(out.at(x, y, c), e, 1e-4 * (1 + std::abs(e))) << x << "," << y << "," << c;
      }
}

TEST_F(Nearfield, FailureCasesAndLayers) {
  Relighter r = make("nearfield", 0.25);
  Image out;
  auto ambient = pkg_->ambient();
  ASSERT_TRUE(ambient.ok());
  // Behind the object, NaN, zero direction with a cone: ambient only, never NaN.
  std::vector<VirtualLight> unlit = {towards_object({0, 0, 3.0}), towards_object({NAN, 0, 0.5})};
  VirtualLight zero = towards_object({0, 0, 0.5}, 20.0);
  zero.direction = glm::dvec3(0.0);
  unlit.push_back(zero);
  for (const VirtualLight& l : unlit) {
    auto info = r.render(l, &out);
    ASSERT_TRUE(info.ok());
    EXPECT_FALSE(info->query.lit);
    for (size_t j = 0; j < out.size(); ++j)
      ASSERT_NEAR(out.pixels[j], 0.25f * half_to_float((*ambient)->pixels[j]), 1e-5);
  }
  // Parallel to the plane, far outside the hull, with a cone: finite, non-negative.
  for (const VirtualLight& l :
       {towards_object({5.0, -4.0, 0.2}, 25.0), towards_object({0.0, 0.0, 1.79})}) {
    ASSERT_TRUE(r.render(l, &out).ok());
    for (float v : out.pixels) ASSERT_TRUE(std::isfinite(v) && v >= 0.0f);
  }
  // Layers: I equals the frame; S is the nearfield blend.
  const VirtualLight l = towards_object({0.02, 0.0, 0.6}, 30.0);
  ASSERT_TRUE(r.render(l, &out).ok());
  FrameLayers layers;
  ASSERT_TRUE(r.render_layers(l, &layers).ok());
  for (size_t j = 0; j < out.size(); ++j) ASSERT_NEAR(layers.I.pixels[j], out.pixels[j], 1e-5);
}

// With a depth map a surface point can stand in front of the proxy plane; a flashlight past it
// (between it and the proxy plane) lights its back, which no photograph shows: dark, never the
// mirrored light on the other side.
TEST_F(Nearfield, ALightPastTheSurfaceLightsNothing) {
  Manifest m = test_manifest(grid_positions(5, 0.1), 32, 24);
  auto w = PackageWriter::begin(dir_ / "z.vlight", m);
  ASSERT_TRUE(w.ok());
  for (int i = 0; i < 25; ++i) ASSERT_TRUE(w->add_image(i, test_image(32, 24, i)).ok());
  ASSERT_TRUE(
      w->set_depth(Image(32, 24, 1, 1.0f)).ok());  // every surface 1 m away; the proxy at 1.8
  ASSERT_TRUE(w->commit().ok());
  auto pkg = Package::open(dir_ / "z.vlight");
  ASSERT_TRUE(pkg.ok());
  RelightOptions o;
  o.method = *parse_method("nearfield");
  auto r = Relighter::create(*pkg, o);
  ASSERT_TRUE(r.ok()) << r.message();
  Image out;
  VirtualLight past;
  past.position = {0.0, 0.0, 1.3};
  past.direction = {0, 0, 1};
  ASSERT_TRUE(r->render(past, &out).ok());
  for (float v : out.pixels) ASSERT_EQ(v, 0.0f);
  VirtualLight before = past;
  before.position.z = 0.5;
  ASSERT_TRUE(r->render(before, &out).ok());
  double sum = 0;
  for (float v : out.pixels) {
    ASSERT_TRUE(std::isfinite(v));
    sum += v;
  }
  EXPECT_GT(sum, 0.0);
}

TEST_F(Nearfield, NeedsAPlanarPackage) {
  Manifest m = test_manifest(std::vector<glm::dvec3>(3), 8, 8);
  m.domain.kind = DomainKind::kDirectional;
  m.domain.object_center = glm::dvec3(0.0);
  m.lights[0].direction = {0, 0, -1};
  m.lights[1].direction = glm::normalize(glm::dvec3(0.3, 0, -1));
  m.lights[2].direction = glm::normalize(glm::dvec3(0, 0.3, -1));
  auto w = PackageWriter::begin(dir_ / "d.vlight", m);
  ASSERT_TRUE(w.ok());
  for (int i = 0; i < 3; ++i) ASSERT_TRUE(w->add_image(i, test_image(8, 8, i)).ok());
  ASSERT_TRUE(w->commit().ok());
  auto pkg = Package::open(dir_ / "d.vlight");
  ASSERT_TRUE(pkg.ok());
  RelightOptions o;
  o.method = *parse_method("nearfield");
  auto r = Relighter::create(*pkg, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("planar"), std::string::npos) << r.message();
}

TEST(Rbf, SmoothNormalisedAndNearlyExactAtSamples) {
  auto positions = grid_positions(6, 0.1);
  Manifest m = test_manifest(positions, 4, 4);
  auto grid = LightGrid::build(m.domain, m.lights);
  ASSERT_TRUE(grid.ok());
  auto rbf = make_interpolant(*grid, *parse_method("rbf"));
  ASSERT_NE(rbf, nullptr);
  EXPECT_EQ(parse_method("rbf")->name(), "rbf");
  auto at = [&](double x, double y) {
    VirtualLight l;
    l.position = {x, y, 0};
    Weights w;
    rbf->weights(grid->query(l), &w);
    return w;
  };
  // At an interior sample: its own weight dominates (width 0.35 x spacing: measured 0.94).
  Weights w = at(positions[14].x, positions[14].y);
  EXPECT_NEAR(w.sum(), 1.0, 1e-12);
  double self = 0;
  for (const Weight& x : w)
    if (x.sample == 14) self = x.weight;
  EXPECT_GT(self, 0.9);
  EXPECT_LT(self, 1.0);
  // Midway between two samples: equal weights for the pair.
  w = at((positions[14].x + positions[15].x) / 2, positions[14].y);
  std::map<int, double> mw;
  for (const Weight& x : w) mw[x.sample] = x.weight;
  EXPECT_NEAR(mw[14], mw[15], 1e-9);
  // Continuous: small steps change the weights little (nearest jumps by 2 at a midpoint).
  double worst = 0;
  Weights prev = at(-0.2, 0.013);
  for (double x = -0.2; x <= 0.2; x += 1e-4) {
    Weights cur = at(x, 0.013);
    std::map<int, double> a, b;
    for (const Weight& e : prev) a[e.sample] += e.weight;
    for (const Weight& e : cur) b[e.sample] += e.weight;
    double change = 0;
    for (auto& [k, v] : a) change += std::abs(v - b[k]);
    for (auto& [k, v] : b)
      if (!a.count(k)) change += v;
    worst = std::max(worst, change);
    prev = cur;
  }
  EXPECT_LT(worst, 0.02);
  // One sample, duplicates, and an unlit query.
  Manifest one = test_manifest({{0, 0, 0}}, 4, 4);
  auto g1 = LightGrid::build(one.domain, one.lights);
  auto r1 = make_interpolant(*g1, *parse_method("rbf"));
  VirtualLight l;
  l.position = {0.3, 0.1, 0};
  Weights w1;
  r1->weights(g1->query(l), &w1);
  ASSERT_EQ(w1.count, 1);
  EXPECT_EQ(w1.items[0].weight, 1.0);
  Manifest dup = test_manifest({{0, 0, 0}, {0, 0, 0}, {0.1, 0, 0}}, 4, 4);
  auto g2 = LightGrid::build(dup.domain, dup.lights);
  auto r2 = make_interpolant(*g2, *parse_method("rbf"));
  r2->weights(g2->query(l), &w1);
  EXPECT_NEAR(w1.sum(), 1.0, 1e-12);
  for (const Weight& x : w1) EXPECT_TRUE(std::isfinite(x.weight));
  l.position = {0, 0, 5};
  l.cone_half_angle_deg = 10.0;
  rbf->weights(grid->query(l), &w1);
  EXPECT_EQ(w1.count, 0);
}

}  // namespace
}  // namespace vlight::test
