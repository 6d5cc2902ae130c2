// Real photographs: ingest the rti-icon RTI capture (72 JPEGs + dirs.lp, ../shared/datasets),
// check the package, and measure leave-one-out relighting accuracy: each photograph predicted
// from the other 71, PSNR on 8-bit sRGB. Skipped when the dataset is absent.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>

#include "image_metrics.h"
#include "test_support.h"
#include "vlight/capture/ingest.h"
#include "vlight/eval/evaluate.h"
#include "vlight/lightfield/blend.h"
#include "vlight/lightfield/interpolants.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/reflectance_model.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
namespace fs = std::filesystem;

// Asserted mean leave-one-out PSNR (8-bit sRGB); measured values are printed and in the README.
// Measured: nearest 26.59 dB, knn:4 29.49 dB, delaunay 32.07 dB, kernel 32.34 dB; fitted in
// display / linear values: ptm 23.44 / 19.19, hsh:2 23.46 / 18.78, hsh:3 25.57 / 19.08 dB.
constexpr double kMinKnnDb = 28.5;
constexpr double kMinDelaunayDb = 31.0;
constexpr double kMinHsh3DisplayDb = 25.0;
constexpr double kMinDisplayOverLinearDb = 3.5;  // why display-referred fits are the default

// The capture's photographs and dirs.lp into a package at `dest`.
auto ingest_icon(const fs::path& data, const fs::path& dest) {
  capture::IngestOptions o;
  o.folder = data;
  o.lp = data / "dirs.lp";
  o.progress = false;
  return capture::ingest(o, dest);
}

TEST(RtiIcon, IngestCheckAndLeaveOneOut) {
  const fs::path data = fs::path(VLIGHT_SHARED_DIR) / "datasets/rti-icon";
  if (!fs::exists(data / "dirs.lp")) GTEST_SKIP() << data << " is absent";
  TempDir dir;
  auto r = ingest_icon(data, dir / "icon.vlight");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->images, 72);
  EXPECT_TRUE(r->warnings.empty());
  EXPECT_TRUE(check_package(dir / "icon.vlight").empty());
  auto pkg = Package::open(dir / "icon.vlight");
  ASSERT_TRUE(pkg.ok());
  const auto& lights = pkg->manifest().lights;
  const int n = int(lights.size());
  std::map<std::string, double> mean;
  for (const char* method : {"nearest", "knn:4", "delaunay"}) {
    double sum = 0;
    for (int held = 0; held < n; ++held) {
      std::vector<LightSample> rest;
      std::vector<int> original;
      for (int i = 0; i < n; ++i)
        if (i != held) rest.push_back(lights[i]), original.push_back(i);
      auto grid = LightGrid::build(pkg->manifest().domain, rest);
      ASSERT_TRUE(grid.ok());
      auto interp = make_interpolant(*grid, *parse_method(method));
      VirtualLight l;
      l.position = lights[held].direction;  // directional: the light's direction from the object
      l.direction = -l.position;
      Weights w;
      interp->weights(grid->query(l), &w);
      ASSERT_GE(w.count, 1);
      std::vector<BlendInput> in;
      for (const auto& x : w) {
        BlendInput b;
        b.pixels = (*pkg->image(original[x.sample]))->pixels.data();
        b.weight[0] = b.weight[1] = b.weight[2] = float(x.weight);
        in.push_back(b);
      }
      const Camera& c = pkg->manifest().camera;
      Image predicted(c.width, c.height, 3);
      blend(in.data(), int(in.size()), predicted.pixels.size(), predicted.pixels.data());
      sum += psnr_srgb8(predicted, to_float(**pkg->image(held)));
    }
    mean[method] = sum / n;
    std::printf(
        "rti-icon leave-one-out (%d photographs, 402x395): %-9s mean %.2f dB (8-bit sRGB)\n", n,
        method, mean[method]);
  }
  // kernel through the relighter: its width and lambda fitted by leave-one-out over the other
  // 71 photographs only (RelightOptions::lights), then the held-out light rendered.
  {
    double sum = 0;
    for (int held = 0; held < n; ++held) {
      RelightOptions ro;
      ro.method = *parse_method("kernel");
      for (int i = 0; i < n; ++i)
        if (i != held) ro.lights.push_back(i);
      auto relighter = Relighter::create(*pkg, ro);
      ASSERT_TRUE(relighter.ok()) << relighter.message();
      VirtualLight l;
      l.position = lights[held].direction;
      l.direction = -l.position;
      Image predicted;
      ASSERT_TRUE(relighter->render(l, &predicted).ok());
      sum += psnr_srgb8(predicted, to_float(**pkg->image(held)));
    }
    mean["kernel"] = sum / n;
    std::printf(
        "rti-icon leave-one-out (%d photographs, 402x395): kernel    mean %.2f dB (8-bit sRGB)\n",
        n, mean["kernel"]);
  }
  // Fitted models, both fit spaces: each photograph predicted by the fit of the other 71, in
  // closed form (checked against explicit refits below).
  for (const char* name : {"ptm", "hsh:2", "hsh:3"}) {
    for (FitSpace space : {FitSpace::kLinear, FitSpace::kDisplay}) {
      FitOptions o;
      o.spec = *parse_model_spec(name);
      o.space = space;
      auto model = fit_model(*pkg, o);
      ASSERT_TRUE(model.ok()) << model.message();
      double sum = 0;
      for (int held = 0; held < n; ++held) {
        auto predicted = predict_left_out(*model, *pkg, held);
        ASSERT_TRUE(predicted.ok()) << predicted.message();
        sum += psnr_srgb8(*predicted, to_float(**pkg->image(held)));
      }
      const std::string key = std::string(name) + " " + to_string(space);
      mean[key] = sum / n;
      std::printf(
          "rti-icon leave-one-out (%d photographs, 402x395): %-15s mean %.2f dB (8-bit sRGB)\n", n,
          key.c_str(), mean[key]);
    }
  }
  // The closed form against explicit fits of 71 photographs, on two of them.
  for (int held : {5, 40}) {
    FitOptions o;
    o.spec = *parse_model_spec("hsh:3");
    auto full = fit_model(*pkg, o);
    ASSERT_TRUE(full.ok());
    auto closed = predict_left_out(*full, *pkg, held);
    ASSERT_TRUE(closed.ok());
    o.exclude = {held};
    auto refit = fit_model(*pkg, o);
    ASSERT_TRUE(refit.ok());
    Image explicit_prediction;
    refit->evaluate(full->fit_directions[held], glm::dvec3(1.0), &explicit_prediction);
    EXPECT_GT(psnr_srgb8(*closed, explicit_prediction), 50.0) << "held " << held;
  }

  EXPECT_GT(mean["knn:4"], kMinKnnDb);
  EXPECT_GT(mean["delaunay"], kMinDelaunayDb);
  EXPECT_GT(mean["delaunay"], mean["nearest"] + 4.0);
  // Measured 32.34 dB in its default display space (29.25 in linear values), 0.27 over
  // delaunay: the bound is 3 dB under it (a fixed width lost 7).
  EXPECT_GT(mean["kernel"], mean["delaunay"] - 3.0);
  EXPECT_GT(mean["kernel"], mean["delaunay"] - 0.3);
  EXPECT_GT(mean["hsh:3 display"], kMinHsh3DisplayDb);
  for (const char* name : {"ptm", "hsh:2", "hsh:3"})
    EXPECT_GT(mean[std::string(name) + " display"],
              mean[std::string(name) + " linear"] + kMinDisplayOverLinearDb)
        << name;
}

// eval --auto's choice, made by leave-one-out on a third of the photographs (lights 0, 3, 6,
// ...), checked on another third it never saw (lights 1, 4, 7, ...): within 0.3 dB of the best
// method there.
TEST(RtiIcon, AutoChoiceHoldsOnPhotographsItWasNotMadeOn) {
  const fs::path data = fs::path(VLIGHT_SHARED_DIR) / "datasets/rti-icon";
  if (!fs::exists(data / "dirs.lp")) GTEST_SKIP() << data << " is absent";
  TempDir dir;
  ASSERT_TRUE(ingest_icon(data, dir / "icon.vlight").ok());
  auto pkg = Package::open(dir / "icon.vlight");
  ASSERT_TRUE(pkg.ok());
  eval::EvalOptions o;
  o.methods = eval::auto_candidates(*pkg);
  o.timing_runs = 3;
  o.progress = false;
  for (int i = 0; i < pkg->size(); i += 3) o.held_out.push_back(i);
  auto choose = eval::evaluate(*pkg, o);
  ASSERT_TRUE(choose.ok()) << choose.message();
  ASSERT_FALSE(choose->auto_method.empty());
  o.held_out.clear();
  for (int i = 1; i < pkg->size(); i += 3) o.held_out.push_back(i);
  auto check = eval::evaluate(*pkg, o);
  ASSERT_TRUE(check.ok()) << check.message();
  double best = -1e300, chosen = -1e300;
  std::string best_name;
  for (const auto& m : check->methods) {
    if (!m.error.empty()) continue;
    std::printf("rti-icon held-out third: %-18s %.2f dB\n", m.method.c_str(), m.mean.psnr_srgb8_db);
    if (m.mean.psnr_srgb8_db > best) best = m.mean.psnr_srgb8_db, best_name = m.method;
    if (m.method == choose->auto_method) chosen = m.mean.psnr_srgb8_db;
  }
  std::printf("rti-icon: auto chose %s (%s); on the other third %.2f dB, best %s %.2f dB\n",
              choose->auto_method.c_str(), choose->auto_reason.c_str(), chosen, best_name.c_str(),
              best);
  EXPECT_GT(chosen, best - 0.3);
}

}  // namespace
}  // namespace vlight::test
