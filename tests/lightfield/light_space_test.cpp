// Working spaces (display-referred blends), light-space compression (kernel:K) and the
// package's recommendation (issue 12).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "lightfield_fixtures.h"
#include "vlight/lightfield/reflectance_model.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

constexpr int kW = 16, kH = 12;

// A 3x3 grid of lights at 0.2 m whose images are `image(i)`.
template <class F>
void write_package(const std::filesystem::path& dest, F image) {
  const auto positions = grid_positions(3, 0.2);
  auto writer = PackageWriter::begin(dest, test_manifest(positions, kW, kH));
  ASSERT_TRUE(writer.ok()) << writer.message();
  for (int i = 0; i < int(positions.size()); ++i) ASSERT_TRUE(writer->add_image(i, image(i)).ok());
  ASSERT_TRUE(writer->commit().ok());
}

Relighter relighter(const Package& p, const std::string& method, std::vector<int> lights = {},
                    double width = 0) {
  RelightOptions o;
  o.method = *parse_method(method);
  o.lights = std::move(lights);
  o.kernel_width = width;
  auto r = Relighter::create(p, o);
  EXPECT_TRUE(r.ok()) << method << ": " << (r.ok() ? "" : r.message());
  return std::move(*r);
}

VirtualLight at(double x, double y) {
  VirtualLight l;
  l.position = {x, y, 0.0};
  l.direction = glm::dvec3(0.0, 0.0, 1.8) - l.position;
  return l;
}

double max_abs_diff(const Image& a, const Image& b) {
  double m = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i)
    m = std::max(m, double(std::abs(a.pixels[i] - b.pixels[i])));
  return m;
}

TEST(LightSpace, DisplayBlendAtACapturedLightIsItsPhotograph) {
  TempDir dir;
  write_package(dir / "p.vlight", [](int i) { return test_image(kW, kH, i); });
  auto p = Package::open(dir / "p.vlight");
  ASSERT_TRUE(p.ok());
  Relighter r = relighter(*p, "delaunay@display");
  Image out;
  ASSERT_TRUE(r.render(at(0.2, 0.0), &out).ok());  // light 5, exactly
  const Image photo = to_float(**p->image(5));
  // Half rounding of the display-encoded value, decoded (slope <= 2.4): < 2e-3.
  EXPECT_LT(max_abs_diff(out, photo), 2e-3);
}

TEST(LightSpace, DisplayBlendDecodesTheBlendOfEncodedImages) {
  TempDir dir;
  write_package(dir / "p.vlight", [](int i) { return test_image(kW, kH, i); });
  auto p = Package::open(dir / "p.vlight");
  ASSERT_TRUE(p.ok());
  Relighter disp = relighter(*p, "knn:2@display"), lin = relighter(*p, "knn:2@linear");
  Image d, l;
  auto info = disp.render(at(0.1, 0.0), &d);  // halfway between lights 4 and 5
  ASSERT_TRUE(info.ok());
  ASSERT_EQ(info->weights.count, 2);
  ASSERT_TRUE(lin.render(at(0.1, 0.0), &l).ok());
  const Image a = to_float(**p->image(4)), b = to_float(**p->image(5));
  double worst = 0, differs = 0;
  for (size_t j = 0; j < d.pixels.size(); ++j) {
    const float want =
        srgb_decode(0.5f * srgb_encode(a.pixels[j]) + 0.5f * srgb_encode(b.pixels[j]));
    worst = std::max(worst, double(std::abs(d.pixels[j] - want)));
    differs = std::max(differs, double(std::abs(d.pixels[j] - l.pixels[j])));
  }
  EXPECT_LT(worst, 2e-3);
  EXPECT_GT(differs, 0.02);  // a different blend from the linear one
}

// Images of rank 3 over the light axis: kernel:2 (the mean and two planes) is the uncompressed
// kernel, to half precision.
TEST(LightSpace, CompressionIsExactForImagesOfLowRank) {
  TempDir dir;
  const Image b0 = test_image(kW, kH, 100), b1 = test_image(kW, kH, 101),
              b2 = test_image(kW, kH, 102);
  write_package(dir / "p.vlight", [&](int i) {
    Image img(kW, kH, 3);
    const float c1 = float(std::sin(1.3 * i)), c2 = float(std::cos(0.7 * i * i));
    for (size_t j = 0; j < img.pixels.size(); ++j)
      img.pixels[j] =
          1.0f + 0.3f * b0.pixels[j] + 0.2f * c1 * b1.pixels[j] + 0.2f * c2 * b2.pixels[j];
    return img;
  });
  auto p = Package::open(dir / "p.vlight");
  ASSERT_TRUE(p.ok());
  Relighter full = relighter(*p, "kernel@linear", {}, 0.3),
            two = relighter(*p, "kernel:2@linear", {}, 0.3),
            one = relighter(*p, "kernel:1@linear", {}, 0.3);
  // The mean and two planes of 16x12 RGB: half floats in linear space, 8-bit codes in display
  // space; 3 x 9 coefficients.
  EXPECT_GE(two.bytes_held(), size_t(3 * kW * kH * 3 * 2 + 3 * 9 * 4));
  Relighter two_display = relighter(*p, "kernel:2@display", {}, 0.3);
  EXPECT_GE(two_display.bytes_held(), size_t(3 * kW * kH * 3 + 3 * 9 * 4));
  EXPECT_LT(two_display.bytes_held(), size_t(3 * kW * kH * 3 * 2));
  double err2 = 0, err1 = 0;
  for (auto [x, y] : {std::pair{0.07, 0.03}, {-0.13, 0.11}, {0.18, -0.17}}) {
    Image f, c2, c1;
    ASSERT_TRUE(full.render(at(x, y), &f).ok());
    ASSERT_TRUE(two.render(at(x, y), &c2).ok());
    ASSERT_TRUE(one.render(at(x, y), &c1).ok());
    err2 = std::max(err2, max_abs_diff(f, c2));
    err1 = std::max(err1, max_abs_diff(f, c1));
  }
  EXPECT_LT(err2, 4e-3);  // the half-float planes' rounding
  EXPECT_GT(err1, 0.01);  // one plane too few: a real truncation
}

TEST(LightSpace, TruncationErrorFallsWithTheNumberOfPlanes) {
  TempDir dir;
  write_package(dir / "p.vlight", [](int i) { return test_image(kW, kH, i); });
  auto p = Package::open(dir / "p.vlight");
  ASSERT_TRUE(p.ok());
  Relighter full = relighter(*p, "kernel", {}, 0.3);
  double last = HUGE_VAL;
  for (int k : {1, 3, 5, 7}) {
    Relighter c = relighter(*p, "kernel:" + std::to_string(k), {}, 0.3);
    Image a, b;
    ASSERT_TRUE(full.render(at(0.05, 0.07), &a).ok());
    ASSERT_TRUE(c.render(at(0.05, 0.07), &b).ok());
    double sq = 0;
    for (size_t j = 0; j < a.pixels.size(); ++j)
      sq += double(a.pixels[j] - b.pixels[j]) * (a.pixels[j] - b.pixels[j]);
    EXPECT_LT(sq, last) << "kernel:" << k;
    last = sq;
  }
}

// One light, duplicate lights and collinear lights: kernel:K and the display blends stay
// finite with every query status.
TEST(LightSpace, FailureCasesStayFinite) {
  TempDir dir;
  write_package(dir / "p.vlight", [](int i) { return test_image(kW, kH, i); });
  auto p = Package::open(dir / "p.vlight");
  ASSERT_TRUE(p.ok());
  const std::vector<std::vector<int>> sets = {{4}, {0, 0, 1, 1, 4, 4}, {3, 4, 5}, {}};
  for (const std::string m : {"kernel:2", "kernel:1@linear", "delaunay@display", "kernel"})
    for (const auto& lights : sets) {
      Relighter r = relighter(*p, m, lights);
      for (auto l : {at(0.0, 0.0), at(5.0, -3.0), at(0.1, 0.1)}) {
        Image out;
        ASSERT_TRUE(r.render(l, &out).ok());
        for (float v : out.pixels) ASSERT_TRUE(std::isfinite(v)) << m;
      }
      VirtualLight behind = at(0.0, 0.0);
      behind.position.z = 3.0;  // behind the object
      Image out;
      ASSERT_TRUE(r.render(behind, &out).ok());
      for (float v : out.pixels) ASSERT_TRUE(std::isfinite(v)) << m;
    }
}

// Images all alike (black, or one image at every light) leave no principal plane: kernel:K
// is their mean, finite, in both spaces.
TEST(LightSpace, ImagesAllAlikeLeaveOnlyTheMean) {
  TempDir dir;
  const Image one = test_image(kW, kH, 5);
  write_package(dir / "black.vlight", [](int) { return Image(kW, kH, 3, 0.0f); });
  write_package(dir / "same.vlight", [&](int) { return one; });
  for (const char* name : {"black.vlight", "same.vlight"}) {
    auto p = Package::open(dir / name);
    ASSERT_TRUE(p.ok());
    for (const char* m : {"kernel:2", "kernel:3@linear"}) {
      Relighter r = relighter(*p, m);
      for (auto l : {at(0.0, 0.0), at(0.07, -0.11)}) {
        Image out;
        ASSERT_TRUE(r.render(l, &out).ok()) << name << " " << m;
        for (size_t j = 0; j < out.pixels.size(); ++j) {
          ASSERT_TRUE(std::isfinite(out.pixels[j])) << name << " " << m;
          const float want = name[0] == 'b' ? 0.0f : one.pixels[j];
          ASSERT_NEAR(out.pixels[j], want, 0.01f + 0.01f * want) << name << " " << m;
        }
      }
    }
  }
}

// kernel:K as a model file (vlight export --model): written, read back and evaluated on its own
// (render MODEL.exr), it gives the package's frame at the same light.
TEST(KernelModel, TheModelFileRendersThePackagesFrame) {
  TempDir dir;
  write_package(dir / "p.vlight", [](int i) { return test_image(kW, kH, i); });
  auto p = Package::open(dir / "p.vlight");
  ASSERT_TRUE(p.ok());
  const glm::dvec3 centre = p->manifest().domain.object_center;
  // Tolerance: half-float planes in both (linear); 8-bit planes in the package's display frame
  // against the file's half floats (display).
  for (auto [method, tolerance] : {std::pair{"kernel:3@linear", 2e-3},
                                   {"kernel@linear", 2e-3},
                                   {"kernel:3@display", 2e-2},
                                   {"kernel:8", 2e-2}}) {
    RelightOptions o;
    o.method = *parse_method(method);
    auto model = build_model(*p, o);
    ASSERT_TRUE(model.ok()) << method << ": " << model.message();
    EXPECT_EQ(model->spec.basis, ModelSpec::Basis::kKernel);
    EXPECT_EQ(model->space, o.method.space.value_or(FitSpace::kDisplay)) << method;
    ASSERT_TRUE(write_model_exr(dir / "k.exr", *model).ok());
    auto back = read_model_exr(dir / "k.exr");
    ASSERT_TRUE(back.ok()) << back.message();
    EXPECT_EQ(back->spec.name(), model->spec.name());
    EXPECT_EQ(back->kernel.directions.size(), model->kernel.directions.size());
    EXPECT_EQ(back->kernel.width, model->kernel.width);  // JSON keeps every digit
    Relighter r = relighter(*p, method);
    EXPECT_EQ(r.tuning().kernel_width, back->kernel.width) << method;
    double worst = 0;
    for (auto [x, y] : {std::pair{0.07, 0.03}, {-0.13, 0.11}, {0.2, 0.0}}) {
      const VirtualLight l = at(x, y);
      Image want, got;
      ASSERT_TRUE(r.render(l, &want).ok());
      back->evaluate(rig_to_rti_direction(l.position - centre), glm::dvec3(1.0), &got);
      worst = std::max(worst, max_abs_diff(want, got));
    }
    EXPECT_LT(worst, tolerance) << method;
  }
  // Not a per-pixel model: no file.
  RelightOptions o;
  o.method = *parse_method("delaunay");
  EXPECT_FALSE(build_model(*p, o).ok());
}

TEST(KernelModel, ADamagedBasisIsRefusedNamingTheField) {
  TempDir dir;
  write_package(dir / "p.vlight", [](int i) { return test_image(kW, kH, i); });
  auto p = Package::open(dir / "p.vlight");
  ASSERT_TRUE(p.ok());
  RelightOptions o;
  o.method = *parse_method("kernel:2");
  auto model = build_model(*p, o);
  ASSERT_TRUE(model.ok()) << model.message();
  FittedModel bad = *model;
  bad.kernel.directions[3] *= 2.0;
  ASSERT_TRUE(write_model_exr(dir / "bad.exr", bad).ok());
  auto r = read_model_exr(dir / "bad.exr");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("bad.exr: vlight:kernel: directions[3]"), std::string::npos)
      << r.message();
  bad = *model;
  bad.kernel.projection.pop_back();
  EXPECT_FALSE(write_model_exr(dir / "short.exr", bad).ok());
  bad = *model;
  bad.kernel.width = -1;
  ASSERT_TRUE(write_model_exr(dir / "width.exr", bad).ok());
  r = read_model_exr(dir / "width.exr");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("vlight:kernel: width"), std::string::npos) << r.message();
  EXPECT_FALSE(parse_model_spec("kernel:0").ok());
  EXPECT_FALSE(parse_model_spec("kernel:256").ok());
  EXPECT_EQ(parse_model_spec("kernel:24")->terms(), 25);
  // A kernel spec is not a least-squares fit.
  FitOptions fo;
  fo.spec = *parse_model_spec("kernel:4");
  EXPECT_FALSE(fit_model(*p, fo).ok());
}

TEST(LightSpace, NearfieldRefusesTheDisplaySpace) {
  EXPECT_FALSE(parse_method("nearfield@display").ok());
  EXPECT_TRUE(parse_method("nearfield@linear").ok());
  EXPECT_FALSE(parse_method("delaunay@log").ok());
  EXPECT_EQ(parse_method("kernel:24@display")->name(), "kernel:24@display");
  EXPECT_EQ(parse_method("kernel")->name(), "kernel");
  EXPECT_FALSE(parse_method("kernel:0").ok());
}

TEST(Recommendation, ManifestRoundTripAndTheRelighterUsesIt) {
  TempDir dir;
  write_package(dir / "p.vlight", [](int i) { return test_image(kW, kH, i); });
  Recommendation rec;
  rec.method = "kernel:3@linear";
  rec.kernel_width = 0.25;
  rec.kernel_lambda = 0.01;
  rec.psnr_srgb8_db = 31.5;
  rec.queries = 9;
  rec.protocol = "leave_one_out";
  ASSERT_TRUE(save_recommendation(dir / "p.vlight", rec).ok());
  auto p = Package::open(dir / "p.vlight");
  ASSERT_TRUE(p.ok()) << p.message();
  ASSERT_TRUE(p->manifest().recommendation);
  EXPECT_EQ(p->manifest().recommendation->method, "kernel:3@linear");
  EXPECT_DOUBLE_EQ(p->manifest().recommendation->kernel_width, 0.25);
  EXPECT_TRUE(check_package(dir / "p.vlight").empty());
  RelightOptions o;
  ASSERT_TRUE(apply_recommendation(*p, &o).ok());
  EXPECT_EQ(o.method.name(), "kernel:3@linear");
  auto r = Relighter::create(*p, o);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_DOUBLE_EQ(r->tuning().kernel_width, 0.25);  // kept, not chosen again
  EXPECT_DOUBLE_EQ(r->tuning().kernel_lambda, 0.01);

  // Bad recommendations name their field.
  auto text = [&] {
    std::ifstream in(dir / "p.vlight" / "manifest.json");
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  auto with = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    t.replace(at, from.size(), to);
    Manifest m;
    return parse_manifest(t, "manifest.json", &m);
  };
  auto problems = with("\"kernel_width\": 0.25", "\"kernel_width\": -1");
  ASSERT_FALSE(problems.empty());
  EXPECT_EQ(problems[0].field, "recommendation.parameters.kernel_width");
  problems = with("\"method\": \"kernel:3@linear\"", "\"method\": 3");
  ASSERT_FALSE(problems.empty());
  EXPECT_EQ(problems[0].field, "recommendation.method");
  // A method this build does not know: apply_recommendation says where.
  rec.method = "nosuch";
  ASSERT_TRUE(save_recommendation(dir / "p.vlight", rec).ok());
  auto q = Package::open(dir / "p.vlight");
  ASSERT_TRUE(q.ok());
  Status s = apply_recommendation(*q, &o);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("recommendation.method"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace vlight::test
