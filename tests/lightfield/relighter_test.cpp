#include "vlight/lightfield/relighter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <span>

#include "lightfield_fixtures.h"
#include "vlight/lightfield/interpolants.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

class RelighterTest : public ::testing::Test {
 protected:
  void SetUp() override {
    images_ = write_test_package(dir_ / "r.vlight", grid_positions(4, 0.1), 24, 16, true);
    auto p = Package::open(dir_ / "r.vlight");
    ASSERT_TRUE(p.ok()) << p.message();
    pkg_ = std::make_unique<Package>(std::move(*p));
  }
  Relighter make(const std::string& method, double t = 0.0) {
    RelightOptions o;
    o.method = *parse_method(method);
    o.ambient_t = t;
    auto r = Relighter::create(*pkg_, o);
    EXPECT_TRUE(r.ok());
    return std::move(*r);
  }
  static VirtualLight at(glm::dvec3 p, std::optional<double> cone = {}) {
    VirtualLight l;
    l.position = p;
    l.direction = {0, 0, 1};
    l.cone_half_angle_deg = cone;
    return l;
  }
  TempDir dir_;
  std::vector<Image> images_;
  std::unique_ptr<Package> pkg_;
};

TEST_F(RelighterTest, AtACapturedLightReproducesItsImage) {
  for (const char* m : {"nearest", "knn:4", "delaunay"}) {
    Relighter r = make(m);
    Image out;
    for (int i = 0; i < 16; ++i) {
      auto info = r.render(at(pkg_->manifest().lights[i].position), &out);
      ASSERT_TRUE(info.ok()) << info.message();
      auto img = pkg_->image(i);
      for (size_t j = 0; j < out.pixels.size(); ++j)
        ASSERT_EQ(out.pixels[j], half_to_float((*img)->pixels[j])) << m << " light " << i;
    }
  }
}

// Into caller memory (the Python module's arrays): the same frame as into an Image, with the
// ambient term and a cone; a buffer of another size is refused and left untouched.
TEST_F(RelighterTest, RendersIntoCallerMemoryTheFrameItRendersIntoAnImage) {
  for (const char* m : {"delaunay", "ptm"}) {
    Relighter r = make(m, 0.25);
    const VirtualLight light = at({0.03, -0.02, 0.4}, 30.0);
    Image image;
    ASSERT_TRUE(r.render(light, &image).ok());
    std::vector<float> mine(size_t(24) * 16 * 3, -1.0f);
    auto info = r.render(light, std::span<float>(mine));
    ASSERT_TRUE(info.ok()) << info.message();
    EXPECT_EQ(mine, image.pixels) << m;
    std::vector<float> small(mine.size() - 3, -1.0f);
    auto bad = r.render(light, std::span<float>(small));
    ASSERT_FALSE(bad.ok());
    EXPECT_NE(bad.message().find("24x16"), std::string::npos) << bad.message();
    EXPECT_TRUE(std::all_of(small.begin(), small.end(), [](float v) { return v == -1.0f; }));
  }
}

// kernel (its width and lambda fitted by leave-one-out over the package's images) on the cases
// where such systems break: every light, one light, duplicates, collinear lights. Its weights
// sum to 1 and no pixel is NaN.
TEST_F(RelighterTest, KernelKeepsTheFailureCasesFinite) {
  const std::vector<std::vector<int>> subsets = {
      {}, {5}, {5, 5, 6}, {0, 1, 2, 3}, {0, 0, 0, 0, 1, 2, 4, 8}};
  for (const auto& lights : subsets) {
    RelightOptions o;
    o.method = *parse_method("kernel");
    o.lights = lights;
    auto r = Relighter::create(*pkg_, o);
    ASSERT_TRUE(r.ok()) << r.message();
    Image out;
    for (int i : {0, 5, 10, 15}) {
      const glm::dvec3 p = pkg_->manifest().lights[i].position + glm::dvec3(0.013, -0.021, 0);
      auto info = r->render(at(p), &out);
      ASSERT_TRUE(info.ok()) << info.message();
      ASSERT_GE(info->weights.count, 1);
      EXPECT_NEAR(info->weights.sum(), 1.0, 1e-9) << lights.size();
      for (float v : out.pixels) ASSERT_TRUE(std::isfinite(v));
    }
  }
  // With lambda = 0 (the interpolant on its own) it is exact: weight 1 at a captured light.
  Relighter all = make("kernel");
  auto exact = make_interpolant(all.grid(), *parse_method("kernel"));
  for (int i = 0; i < all.grid().size(); ++i) {
    Weights w;
    exact->weights(all.grid().query(at(pkg_->manifest().lights[i].position)), &w);
    ASSERT_EQ(w.count, 1);
    EXPECT_EQ(w.items[0].sample, i);
    EXPECT_EQ(w.items[0].weight, 1.0);
  }
}

// The viewer's background loading: a relighter with stand-ins never reads an image itself; a
// light not loaded yet is replaced by the nearest loaded one, or left out when none is, and the
// ambient term waits for the ambient view. Once all are loaded it is the plain relighter.
TEST_F(RelighterTest, StandInsUseOnlyLoadedImages) {
  RelightOptions o;
  o.method = *parse_method("nearest");
  o.ambient_t = 0.25;
  o.stand_ins = true;
  auto r = Relighter::create(*pkg_, o);
  ASSERT_TRUE(r.ok()) << r.message();
  const auto& lights = pkg_->manifest().lights;
  Image out;
  auto info = r->render(at(lights[5].position), &out);  // nothing loaded yet
  ASSERT_TRUE(info.ok()) << info.message();
  ASSERT_EQ(info->stand_ins.size(), 1u);
  EXPECT_EQ(info->stand_ins[0].sample, 5);
  EXPECT_EQ(info->stand_ins[0].stand_in, -1);
  EXPECT_TRUE(info->ambient_pending);
  for (float v : out.pixels) ASSERT_EQ(v, 0.0f);
  EXPECT_FALSE(pkg_->is_loaded(5));
  EXPECT_FALSE(pkg_->ambient_loaded());

  ASSERT_TRUE(pkg_->image(6).ok());  // light 6, next to 5, stands in for it
  ASSERT_TRUE(pkg_->image(15).ok());
  info = r->render(at(lights[5].position), &out);
  ASSERT_TRUE(info.ok());
  ASSERT_EQ(info->stand_ins.size(), 1u);
  EXPECT_EQ(info->stand_ins[0].stand_in, 6);
  auto six = pkg_->image(6);
  for (size_t j = 0; j < out.pixels.size(); ++j)
    ASSERT_FLOAT_EQ(out.pixels[j], 0.75f * half_to_float((*six)->pixels[j]));
  EXPECT_FALSE(pkg_->is_loaded(5));

  for (int i = 0; i < pkg_->size(); ++i) ASSERT_TRUE(pkg_->image(i).ok());
  ASSERT_TRUE(pkg_->ambient().ok());
  info = r->render(at(lights[5].position), &out);
  ASSERT_TRUE(info.ok());
  EXPECT_TRUE(info->stand_ins.empty());
  EXPECT_FALSE(info->ambient_pending);
  Image plain;
  ASSERT_TRUE(make("nearest", 0.25).render(at(lights[5].position), &plain).ok());
  EXPECT_EQ(out.pixels, plain.pixels);
}

// A stand-in is normalised by its own capture (intensity x exposure), for every method: two
// packages that differ only in how light 4 was exposed (twice as long, twice as bright) give the
// same stand-in frames while only light 4 is loaded.
TEST(RelighterStandIns, NormaliseTheStandInByItsOwnCapture) {
  TempDir dir;
  const auto positions = grid_positions(3, 0.1);
  for (double exposure : {1.0, 2.0}) {
    Manifest m = test_manifest(positions, 24, 16);
    m.lights[4].exposure = exposure;
    auto w = PackageWriter::begin(dir / ("e" + std::to_string(int(exposure)) + ".vlight"), m);
    ASSERT_TRUE(w.ok()) << w.message();
    for (int i = 0; i < 9; ++i) {
      Image img = test_image(24, 16, i);
      if (i == 4)
        for (float& v : img.pixels) v *= float(exposure);
      ASSERT_TRUE(w->add_image(i, img).ok());
    }
    ASSERT_TRUE(w->commit().ok());
  }
  for (const char* method : {"knn:4", "nearfield"}) {
    std::vector<Image> frames;
    for (const char* name : {"e1.vlight", "e2.vlight"}) {
      auto pkg = Package::open(dir / name);
      ASSERT_TRUE(pkg.ok()) << pkg.message();
      ASSERT_TRUE(pkg->image(4).ok());
      RelightOptions o;
      o.method = *parse_method(method);
      o.stand_ins = true;
      o.nearfield_depth = false;
      auto r = Relighter::create(*pkg, o);
      ASSERT_TRUE(r.ok()) << r.message();
      VirtualLight l;
      l.position = {0.07, 0.06, 0.2};
      l.direction = glm::normalize(glm::dvec3(0, 0, 1.8) - l.position);
      frames.emplace_back();
      auto info = r->render(l, &frames.back());
      ASSERT_TRUE(info.ok()) << info.message();
      ASSERT_FALSE(info->stand_ins.empty()) << method;
      for (const StandIn& s : info->stand_ins) EXPECT_EQ(s.stand_in, 4) << method;
    }
    double worst = 0;
    for (size_t j = 0; j < frames[0].pixels.size(); ++j)
      worst = std::max(worst, double(std::abs(frames[0].pixels[j] - frames[1].pixels[j])));
    EXPECT_LT(worst, 2e-3) << method;  // half-float rounding of the doubled image
    double sum = 0;
    for (float v : frames[0].pixels) sum += v;
    EXPECT_GT(sum, 0.0) << method;
  }
}

TEST_F(RelighterTest, AmbientCanChangeBetweenFrames) {
  Relighter r = make("knn:4", 0.0);
  r.set_ambient_t(0.25);
  EXPECT_EQ(r.options().ambient_t, 0.25);
  Image a, b;
  ASSERT_TRUE(r.render(at({0.01, 0.02, 0.3}), &a).ok());
  ASSERT_TRUE(make("knn:4", 0.25).render(at({0.01, 0.02, 0.3}), &b).ok());
  EXPECT_EQ(a.pixels, b.pixels);
  r.set_ambient_t(NAN);
  EXPECT_EQ(r.options().ambient_t, 0.0);
  r.set_ambient_t(3.0);
  EXPECT_EQ(r.options().ambient_t, 1.0);
}

TEST_F(RelighterTest, BlendsWithTheWeightsAndAmbient) {
  Relighter r = make("knn:4", 0.25);
  Image out;
  auto info = r.render(at({0.01, 0.02, 0.3}), &out);
  ASSERT_TRUE(info.ok());
  ASSERT_EQ(info->weights.count, 4);
  auto amb = pkg_->ambient();
  ASSERT_TRUE(amb.ok());
  for (size_t j = 0; j < out.pixels.size(); j += 37) {
    double expect = 0.25 * half_to_float((*amb)->pixels[j]);
    for (const auto& w : info->weights)
      expect += 0.75 * w.weight * half_to_float((*pkg_->image(w.sample))->pixels[j]);
    ASSERT_NEAR(out.pixels[j], expect, 1e-5);
  }
}

TEST_F(RelighterTest, ConeMasksTheImage) {
  Relighter r = make("nearest", 0.0);
  Image out;
  ASSERT_TRUE(r.render(at({0.0, 0.0, 1.2}, 10.0), &out).ok());
  // A narrow cone close to the object: the centre lit, the corners dark.
  const int w = out.width, h = out.height;
  EXPECT_GT(out.at(w / 2, h / 2, 0) + out.at(w / 2, h / 2, 1), 0.0f);
  EXPECT_EQ(out.at(0, 0, 0), 0.0f);
  EXPECT_EQ(out.at(w - 1, h - 1, 2), 0.0f);
}

TEST_F(RelighterTest, FailureCasesGiveAmbientOnlyAndNoNaN) {
  Relighter r = make("delaunay", 0.25);
  auto amb = pkg_->ambient();
  Image out;
  VirtualLight bad[4] = {at({NAN, 0, 1}), at({0, 0, 1}, 20.0), at({0, 0, 3.0}), at({0, 0, 1})};
  bad[1].direction = {0, 0, -1};  // pointing away
  bad[3].direction = {0, 0, 0};   // zero-length
  for (const auto& l : bad) {
    auto info = r.render(l, &out);
    ASSERT_TRUE(info.ok());
    EXPECT_FALSE(info->query.lit);
    for (size_t j = 0; j < out.pixels.size(); ++j) {
      ASSERT_TRUE(std::isfinite(out.pixels[j]));
      ASSERT_NEAR(out.pixels[j], 0.25 * half_to_float((*amb)->pixels[j]), 1e-6);
    }
  }
}

TEST_F(RelighterTest, IntensityScales) {
  Relighter r = make("nearest");
  Image a, b;
  VirtualLight l = at({0.05, 0.05, 0.5});
  ASSERT_TRUE(r.render(l, &a).ok());
  l.intensity = glm::dvec3(2.0);
  ASSERT_TRUE(r.render(l, &b).ok());
  for (size_t j = 0; j < a.pixels.size(); ++j) ASSERT_FLOAT_EQ(b.pixels[j], 2 * a.pixels[j]);
}

TEST(RelightOptions, CheckNamesTheField) {
  RelightOptions o;
  o.ambient_t = 1.5;
  EXPECT_NE(o.check().message().find("ambient"), std::string::npos);
  o.ambient_t = 0.5;
  EXPECT_TRUE(o.check().ok());
}

}  // namespace
}  // namespace vlight::test
