// Fitted models (PTM, HSH): the bases, exact recovery of known coefficients in both fit spaces,
// the closed-form leave-one-out against an explicit refit, the failure cases, the model file,
// and the Relighter's fitted methods.
#include "vlight/lightfield/reflectance_model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "lightfield_fixtures.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

ModelSpec spec_of(const char* name) { return *parse_model_spec(name); }

// Directions over the upper hemisphere (RTI frame), elevation >= 20 degrees: a spiral.
std::vector<glm::dvec3> hemisphere_directions(int n) {
  std::vector<glm::dvec3> d;
  for (int i = 0; i < n; ++i) {
    const double z = 0.35 + 0.64 * (i + 0.5) / n;  // cos(theta) in [0.35, 0.99]
    const double phi = i * 2.399963;               // golden angle
    const double r = std::sqrt(1 - z * z);
    d.push_back({r * std::cos(phi), r * std::sin(phi), z});
  }
  return d;
}

// Images made from known per-pixel coefficients: value = sum_m c_m b_m(l), in `space`, then
// decoded to scene-linear for the images.
struct Synthetic {
  std::vector<Image> coeffs;  // one RGB float plane per term (fit-space units)
  std::vector<HalfImage> images;
  FitInput input;
};

Synthetic make_synthetic(const ModelSpec& spec, FitSpace space, int n, int w = 7, int h = 5) {
  Synthetic s;
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(-0.05f, 0.05f);
  for (int m = 0; m < spec.terms(); ++m) {
    Image c(w, h, 3);
    for (float& v : c.pixels) v = u(rng);
    s.coeffs.push_back(c);
  }
  // A positive constant term keeps every value inside the range where both spaces are smooth.
  const int constant = spec.basis == ModelSpec::Basis::kPtm ? 5 : 0;
  const float cscale = spec.basis == ModelSpec::Basis::kPtm ? 0.5f : 1.2f;
  for (float& v : s.coeffs[constant].pixels) v += cscale;
  auto dirs = hemisphere_directions(n);
  for (const auto& d : dirs) {
    double b[kMaxModelTerms];
    basis_values(spec, d, b);
    Image img(w, h, 3);
    for (size_t j = 0; j < img.size(); ++j) {
      double v = 0;
      for (int m = 0; m < spec.terms(); ++m) v += b[m] * s.coeffs[m].pixels[j];
      img.pixels[j] = space == FitSpace::kDisplay ? srgb_decode(float(v)) : float(v);
    }
    s.images.push_back(to_half(img));
  }
  for (const auto& im : s.images) s.input.images.push_back(&im);
  s.input.directions_rti = dirs;
  s.input.scales.assign(n, glm::dvec3(1.0));
  return s;
}

TEST(ReflectanceModel, ParsesNames) {
  EXPECT_EQ(spec_of("ptm").terms(), 6);
  EXPECT_EQ(spec_of("hsh").name(), "hsh:3");
  EXPECT_EQ(spec_of("hsh:2").terms(), 4);
  EXPECT_EQ(spec_of("hsh:4").terms(), 16);
  EXPECT_FALSE(parse_model_spec("hsh:5").ok());
  EXPECT_FALSE(parse_model_spec("hsh:x").ok());
  EXPECT_FALSE(parse_model_spec("ptm2").ok());
  EXPECT_EQ(*parse_fit_space("linear"), FitSpace::kLinear);
  EXPECT_FALSE(parse_fit_space("log").ok());
  auto m = parse_method("hsh:2");
  ASSERT_TRUE(m.ok());
  EXPECT_TRUE(m->fitted());
  EXPECT_EQ(m->name(), "hsh:2");
  EXPECT_EQ(parse_method("ptm")->name(), "ptm");
}

TEST(ReflectanceModel, PtmBasisIsTheBiquadratic) {
  double b[6];
  basis_values(spec_of("ptm"), {0.3, -0.4, std::sqrt(1 - 0.25)}, b);
  EXPECT_NEAR(b[0], 0.09, 1e-12);
  EXPECT_NEAR(b[1], 0.16, 1e-12);
  EXPECT_NEAR(b[2], -0.12, 1e-12);
  EXPECT_NEAR(b[3], 0.3, 1e-12);
  EXPECT_NEAR(b[4], -0.4, 1e-12);
  EXPECT_EQ(b[5], 1.0);
}

// Hemispherical harmonics are orthonormal over the hemisphere: catches any wrong constant or
// sign in the 16 functions. The grazing-angle clamp (theta <= pi/2 - 0.04) changes the zonal
// terms near the horizon: measured worst deviation 0.083 (term 12), hence the tolerance.
TEST(ReflectanceModel, HshBasisIsOrthonormalOnTheHemisphere) {
  const ModelSpec spec = spec_of("hsh:4");
  const int t = spec.terms();
  std::vector<double> gram(t * t, 0.0);
  const int nt = 400, np = 400;
  double b[kMaxModelTerms];
  for (int i = 0; i < nt; ++i) {
    const double theta = (i + 0.5) / nt * (M_PI / 2);
    for (int j = 0; j < np; ++j) {
      const double phi = (j + 0.5) / np * 2 * M_PI;
      basis_values(
          spec, {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)},
          b);
      const double dw = std::sin(theta) * (M_PI / 2 / nt) * (2 * M_PI / np);
      for (int p = 0; p < t; ++p)
        for (int q = 0; q < t; ++q) gram[p * t + q] += b[p] * b[q] * dw;
    }
  }
  for (int p = 0; p < t; ++p)
    for (int q = 0; q < t; ++q)
      EXPECT_NEAR(gram[p * t + q], p == q ? 1.0 : 0.0, 0.1) << p << "," << q;
}

TEST(ReflectanceModel, FitRecoversKnownCoefficientsInBothSpaces) {
  for (const char* name : {"ptm", "hsh:2", "hsh:3", "hsh:4"}) {
    for (FitSpace space : {FitSpace::kLinear, FitSpace::kDisplay}) {
      SCOPED_TRACE(std::string(name) + " " + to_string(space));
      const ModelSpec spec = spec_of(name);
      Synthetic s = make_synthetic(spec, space, 40);
      FitOptions o;
      o.spec = spec;
      o.space = space;
      auto model = fit_model(s.input, o);
      ASSERT_TRUE(model.ok()) << model.message();
      ASSERT_EQ(int(model->planes.size()), spec.terms());
      double worst = 0;
      for (int m = 0; m < spec.terms(); ++m)
        for (size_t j = 0; j < s.coeffs[m].size(); ++j)
          worst = std::max(worst, std::abs(double(half_to_float(model->planes[m].pixels[j])) -
                                           s.coeffs[m].pixels[j]));
      // Half-float images and coefficients: a few 1e-3 at most.
      EXPECT_LT(worst, 5e-3);
      // Evaluated at a light not in the fit, against the truth (scene-linear).
      const glm::dvec3 l = glm::normalize(glm::dvec3(-0.2, 0.3, 0.9));
      Image out;
      model->evaluate(l, glm::dvec3(1.0), &out);
      double b[kMaxModelTerms];
      basis_values(spec, l, b);
      double err = 0;
      for (size_t j = 0; j < out.size(); ++j) {
        double v = 0;
        for (int m = 0; m < spec.terms(); ++m) v += b[m] * s.coeffs[m].pixels[j];
        const double truth = space == FitSpace::kDisplay ? srgb_decode(float(v)) : v;
        err = std::max(err, std::abs(out.pixels[j] - truth));
      }
      EXPECT_LT(err, 5e-3);
    }
  }
}

TEST(ReflectanceModel, IntensityScalesTheLinearOutput) {
  const ModelSpec spec = spec_of("hsh:3");
  Synthetic s = make_synthetic(spec, FitSpace::kDisplay, 30);
  FitOptions o;
  o.spec = spec;
  auto model = fit_model(s.input, o);
  ASSERT_TRUE(model.ok());
  Image a, b;
  const glm::dvec3 l(0, 0, 1);
  model->evaluate(l, glm::dvec3(1.0), &a);
  model->evaluate(l, glm::dvec3(2.0, 0.5, 0.0), &b);
  for (size_t j = 0; j < a.size(); j += 3) {
    EXPECT_NEAR(b.pixels[j], 2.0f * a.pixels[j], 1e-5f);
    EXPECT_NEAR(b.pixels[j + 1], 0.5f * a.pixels[j + 1], 1e-5f);
    EXPECT_EQ(b.pixels[j + 2], 0.0f);
  }
}

TEST(ReflectanceModel, RefusesTooFewOrDegenerateLights) {
  const ModelSpec spec = spec_of("hsh:3");
  Synthetic s = make_synthetic(spec, FitSpace::kLinear, 8);  // 8 < 9 terms
  FitOptions o;
  o.spec = spec;
  auto r = fit_model(s.input, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("at least 9 lights"), std::string::npos) << r.message();
  // Twelve lights, all from one direction: they cannot determine six PTM terms.
  Synthetic p = make_synthetic(spec_of("ptm"), FitSpace::kLinear, 12);
  p.input.directions_rti.assign(12, glm::dvec3(0.1, 0.2, 0.97));
  o.spec = spec_of("ptm");
  r = fit_model(p.input, o);
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("do not determine"), std::string::npos) << r.message();
  // Excluding lights below the term count fails the same way.
  Synthetic q = make_synthetic(spec_of("ptm"), FitSpace::kLinear, 7);
  o.exclude = {0, 1};
  EXPECT_FALSE(fit_model(q.input, o).ok());
}

// A package whose images follow a model plus noise: the closed-form leave-one-out prediction
// equals an explicit fit without that light.
TEST(ReflectanceModel, ClosedFormLeaveOneOutMatchesAnExplicitRefit) {
  TempDir dir;
  const int w = 9, h = 6, n = 20;
  // Directional package: the rig frame is the RTI frame with y and z flipped.
  Manifest m = test_manifest(std::vector<glm::dvec3>(n), w, h);
  m.domain.kind = DomainKind::kDirectional;
  m.domain.object_center = glm::dvec3(0.0);
  auto dirs = hemisphere_directions(n);
  for (int i = 0; i < n; ++i) m.lights[i].direction = rti_to_rig_direction(dirs[i]);
  auto writer = PackageWriter::begin(dir / "p.vlight", m);
  ASSERT_TRUE(writer.ok()) << writer.message();
  for (int i = 0; i < n; ++i) {
    Image img = test_image(w, h, i);
    for (float& v : img.pixels) v = 0.05f + 0.4f * v;
    ASSERT_TRUE(writer->add_image(i, img).ok());
  }
  ASSERT_TRUE(writer->commit().ok());
  auto pkg = Package::open(dir / "p.vlight");
  ASSERT_TRUE(pkg.ok()) << pkg.message();
  for (const char* name : {"ptm", "hsh:3"}) {
    for (FitSpace space : {FitSpace::kLinear, FitSpace::kDisplay}) {
      SCOPED_TRACE(std::string(name) + " " + to_string(space));
      FitOptions o;
      o.spec = spec_of(name);
      o.space = space;
      auto full = fit_model(*pkg, o);
      ASSERT_TRUE(full.ok()) << full.message();
      for (int held : {0, 7, 19}) {
        auto closed = predict_left_out(*full, *pkg, held);
        ASSERT_TRUE(closed.ok()) << closed.message();
        FitOptions e = o;
        e.exclude = {held};
        auto refit = fit_model(*pkg, e);
        ASSERT_TRUE(refit.ok()) << refit.message();
        Image explicit_prediction;
        refit->evaluate(dirs[held], glm::dvec3(1.0), &explicit_prediction);
        double worst = 0;
        for (size_t j = 0; j < closed->size(); ++j)
          worst =
              std::max(worst, double(std::abs(closed->pixels[j] - explicit_prediction.pixels[j])));
        EXPECT_LT(worst, 2e-3) << "held " << held;
      }
    }
  }
  // Not a fit of all lights: refused.
  FitOptions o;
  o.spec = spec_of("ptm");
  o.exclude = {3};
  auto partial = fit_model(*pkg, o);
  ASSERT_TRUE(partial.ok());
  EXPECT_FALSE(predict_left_out(*partial, *pkg, 3).ok());
}

TEST(ReflectanceModel, ModelFileRoundTripsExactly) {
  TempDir dir;
  Synthetic s = make_synthetic(spec_of("hsh:3"), FitSpace::kDisplay, 30);
  FitOptions o;
  o.spec = spec_of("hsh:3");
  auto model = fit_model(s.input, o);
  ASSERT_TRUE(model.ok());
  ASSERT_TRUE(write_model_exr(dir / "m.exr", *model).ok());
  EXPECT_TRUE(is_model_exr(dir / "m.exr"));
  auto back = read_model_exr(dir / "m.exr");
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_EQ(back->spec.name(), "hsh:3");
  EXPECT_EQ(back->space, FitSpace::kDisplay);
  ASSERT_EQ(back->planes.size(), model->planes.size());
  for (size_t m = 0; m < back->planes.size(); ++m)
    EXPECT_EQ(back->planes[m].pixels, model->planes[m].pixels) << "term " << m;
  // An ordinary EXR is not a model file, and says which field is missing.
  ASSERT_TRUE(write_exr(dir / "plain.exr", test_image(4, 4, 1)).ok());
  EXPECT_FALSE(is_model_exr(dir / "plain.exr"));
  auto plain = read_model_exr(dir / "plain.exr");
  ASSERT_FALSE(plain.ok());
  EXPECT_NE(plain.message().find("vlight:model"), std::string::npos) << plain.message();
  EXPECT_FALSE(read_model_exr(dir / "absent.exr").ok());
}

TEST(ReflectanceModel, RelighterEvaluatesTheFitAndKeepsTheFailureCases) {
  TempDir dir;
  auto positions = grid_positions(5, 0.1);
  write_test_package(dir / "p.vlight", positions, 16, 12, /*ambient=*/true);
  auto pkg = Package::open(dir / "p.vlight");
  ASSERT_TRUE(pkg.ok());
  RelightOptions o;
  o.method = *parse_method("ptm");
  o.ambient_t = 0.25;
  auto r = Relighter::create(*pkg, o);
  ASSERT_TRUE(r.ok()) << r.message();
  ASSERT_NE(r->model(), nullptr);
  EXPECT_EQ(r->model()->spec.name(), "ptm");
  // The registry's memory trait is what the method holds: its model planes, per pixel.
  const size_t pixels = size_t(16) * 12;
  EXPECT_GE(r->bytes_held(),
            size_t(o.method.traits().bytes_per_pixel(o.method.parameter)) * pixels);
  EXPECT_LT(r->bytes_held(),
            size_t(o.method.traits().bytes_per_pixel(o.method.parameter)) * pixels + 4096);
  VirtualLight light;
  light.position = positions[6];
  light.direction = pkg->manifest().domain.object_center - light.position;
  Image frame;
  auto info = r->render(light, &frame);
  ASSERT_TRUE(info.ok()) << info.message();
  EXPECT_TRUE(info->query.lit);
  EXPECT_EQ(info->weights.count, 0);
  // The frame is Eq. 1 with S the model at the light's direction.
  FrameLayers layers;
  ASSERT_TRUE(r->render_layers(light, &layers).ok());
  Image S;
  r->model()->evaluate(info->model_direction, glm::dvec3(1.0), &S);
  for (size_t j = 0; j < frame.size(); ++j) {
    EXPECT_NEAR(layers.S.pixels[j], S.pixels[j], 1e-6f);
    EXPECT_NEAR(frame.pixels[j], layers.I.pixels[j], 1e-4f);
    ASSERT_TRUE(std::isfinite(frame.pixels[j]));
    ASSERT_GE(frame.pixels[j], 0.0f);
  }
  // Behind the object: ambient only.
  light.position = {0, 0, 5};
  info = r->render(light, &frame);
  ASSERT_TRUE(info.ok());
  EXPECT_FALSE(info->query.lit);
  auto ambient = pkg->ambient();
  ASSERT_TRUE(ambient.ok());
  for (size_t j = 0; j < frame.size(); ++j)
    EXPECT_NEAR(frame.pixels[j], 0.25f * half_to_float((*ambient)->pixels[j]), 1e-4f);
  // NaN pose: no NaN in the image.
  light.position = {std::nan(""), 0, 0};
  info = r->render(light, &frame);
  ASSERT_TRUE(info.ok());
  for (float v : frame.pixels) ASSERT_TRUE(std::isfinite(v));
}

// Within a cache budget the images do not fit in, a fit streams them through it, half the
// budget at a time, instead of holding every image while it fits: the same model, bit for bit,
// and the cache never holds more than the budget and half of it (at least one image). A fit
// whose float sums would cost more than the images (hsh:3: 9 terms, 18 images' worth, over 14
// images) holds the images instead.
TEST(ReflectanceModel, AFitStaysWithinTheCacheBudget) {
  TempDir dir;
  write_test_package(dir / "p.vlight", grid_positions(5, 0.1), 16, 12);
  struct Case {
    const char* method;
    double budget_images;  // the budget, in images
    std::vector<int> lights;
    bool streams;
  };
  const std::vector<Case> cases = {
      {"ptm", 2.5, {}, true},    // chunks of one image
      {"hsh:3", 7.0, {}, true},  // chunks of 3, the last of 1
      {"ptm", 7.0, {0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 1}, true},  // a subset: 14
      {"hsh:3", 2.5, {0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 1}, false},
  };
  for (const Case& c : cases) {
    auto whole = Package::open(dir / "p.vlight"), budgeted = Package::open(dir / "p.vlight");
    ASSERT_TRUE(whole.ok() && budgeted.ok());
    const uint64_t image = budgeted->image_bytes();
    budgeted->set_cache_budget(uint64_t(c.budget_images * double(image)));
    RelightOptions o;
    o.method = *parse_method(c.method);
    o.lights = c.lights;
    auto a = Relighter::create(*whole, o);
    auto b = Relighter::create(*budgeted, o);
    ASSERT_TRUE(a.ok()) << c.method << ": " << a.message();
    ASSERT_TRUE(b.ok()) << c.method << ": " << b.message();
    ASSERT_NE(a->model(), nullptr);
    ASSERT_NE(b->model(), nullptr);
    ASSERT_EQ(a->model()->planes.size(), b->model()->planes.size());
    for (size_t m = 0; m < a->model()->planes.size(); ++m)
      EXPECT_EQ(a->model()->planes[m].pixels, b->model()->planes[m].pixels) << c.method << m;
    const uint64_t used = c.lights.empty() ? 25 : c.lights.size();
    EXPECT_EQ(whole->cache_peak_bytes(), used * image) << c.method;
    const uint64_t budget = budgeted->cache_budget();
    if (c.streams)
      EXPECT_LE(budgeted->cache_peak_bytes(), budget + std::max(image, budget / 2)) << c.method;
    else
      EXPECT_EQ(budgeted->cache_peak_bytes(), used * image) << c.method;
  }
}

TEST(ReflectanceModel, RenderModelWithoutAPackage) {
  Synthetic s = make_synthetic(spec_of("ptm"), FitSpace::kDisplay, 20);
  FitOptions o;
  o.spec = spec_of("ptm");
  auto model = fit_model(s.input, o);
  ASSERT_TRUE(model.ok());
  VirtualLight l;
  l.position = {0.2, -0.3, -1.0};  // rig frame: in front of the object, above (y down)
  Image out;
  FrameInfo info = render_model(*model, l, &out);
  EXPECT_TRUE(info.query.lit);
  const glm::dvec3 rti = glm::normalize(glm::dvec3(0.2, 0.3, 1.0));
  EXPECT_NEAR(info.model_direction.x, rti.x, 1e-12);
  EXPECT_NEAR(info.model_direction.y, rti.y, 1e-12);
  Image direct;
  model->evaluate(rti, glm::dvec3(1.0), &direct);
  EXPECT_EQ(out.pixels, direct.pixels);
  l.position = {0, 0, 1};
  info = render_model(*model, l, &out);
  EXPECT_EQ(info.query.status, QueryStatus::kBehindObject);
  for (float v : out.pixels) EXPECT_EQ(v, 0.0f);
  l.position = {0, 0, 0};
  EXPECT_EQ(render_model(*model, l, &out).query.status, QueryStatus::kZeroDirection);
  l.position = {INFINITY, 0, 0};
  EXPECT_EQ(render_model(*model, l, &out).query.status, QueryStatus::kInvalidPose);
}

// The display decode (vectorised and portable: this suite runs under both) against the exact
// curve, over values below 0, inside [0, 1], above 1 and NaN, with an odd-sized tail.
TEST(ReflectanceModel, DisplayDecodeFollowsTheCurve) {
  FittedModel m;
  m.spec = spec_of("hsh:2");
  m.space = FitSpace::kDisplay;
  m.width = 37;
  m.height = 3;
  const size_t n = size_t(m.width) * m.height * 3;
  const double b0 = 1 / std::sqrt(2 * M_PI);  // the constant HSH term
  std::vector<float> want(n);
  for (int t = 0; t < 4; ++t) {
    HalfImage p;
    p.width = m.width;
    p.height = m.height;
    p.channels = 3;
    p.pixels.assign(n, float_to_half(0.0f));
    if (t == 0)
      for (size_t j = 0; j < n; ++j) {
        const float v = j % 17 == 0 ? NAN : -0.2f + 1.6f * float(j) / float(n);
        p.pixels[j] = float_to_half(float(v / b0));
        want[j] = srgb_decode(float(half_to_float(p.pixels[j]) * b0));
      }
    m.planes.push_back(p);
  }
  Image out;
  m.evaluate({0, 0, 1}, glm::dvec3(1.0, 2.0, 0.5), &out);
  for (size_t j = 0; j < n; ++j) {
    const float s = j % 3 == 0 ? 1.0f : j % 3 == 1 ? 2.0f : 0.5f;
    ASSERT_TRUE(std::isfinite(out.pixels[j])) << j;
    EXPECT_NEAR(out.pixels[j], s * want[j], 2e-6f + 1e-5f * s * want[j]) << j;
  }
}

// The per-frame decode (a polynomial under AVX2, a table otherwise) over a million values of
// [0, 1.25): within 5e-7 of the curve (measured: 3e-7 for both).
TEST(ReflectanceModel, DisplayDecodeIsWithinHalfAMillionthEverywhere) {
  constexpr size_t kN = 1 << 20;
  std::vector<float> v(kN);
  for (size_t j = 0; j < kN; ++j) v[j] = 1.25f * float(j) / float(kN);
  const float one[3] = {1, 1, 1};
  std::vector<float> got = v;
  srgb_decode_span(got.data(), kN, one);
  double worst = 0;
  for (size_t j = 0; j < kN; ++j)
    worst = std::max(
        worst, std::abs(double(got[j]) - std::pow((v[j] + 0.055) / 1.055, 2.4) * (v[j] > 0.04045f) -
                        v[j] / 12.92 * (v[j] <= 0.04045f)));
  EXPECT_LT(worst, 5e-7);
}

TEST(ReflectanceModel, SrgbCurveRoundTrips) {
  for (float v : {0.0f, 0.001f, 0.02f, 0.2f, 0.5f, 1.0f, 3.0f})
    EXPECT_NEAR(srgb_decode(srgb_encode(v)), v, 1e-5f * std::max(1.0f, v));
  EXPECT_EQ(srgb_encode(-1.0f), 0.0f);
  EXPECT_EQ(srgb_encode(NAN), 0.0f);
  EXPECT_EQ(srgb_decode(NAN), 0.0f);
}

}  // namespace
}  // namespace vlight::test
