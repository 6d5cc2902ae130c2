// Relighting accuracy on the synthetic sample scene, against ground truth rendered by the same
// synthetic capture: exact at captured lights; at held-out grid midpoints, delaunay and knn:4
// beat the paper's nearest selection by a measured margin.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>

#include "image_metrics.h"
#include "test_support.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/capture/synth.h"
#include "vlight/eval/evaluate.h"
#include "vlight/eval/metrics.h"
#include "vlight/lightfield/light_flow.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
using namespace vlight::capture;

// Margins asserted over nearest (mean 8-bit sRGB PSNR at grid midpoints); see the measured
// values printed by the test and recorded in the README.
constexpr double kDelaunayMarginDb = 1.5;  // measured 2.45 dB (25.02 vs 22.57)
constexpr double kKnnMarginDb = 1.5;       // measured 2.36 dB (24.93 vs 22.57)
// Off the plane (the flashlight case), nearfield over the paper's knn:4 selection.
constexpr double kNearfieldMarginDb = 5.0;  // measured 7.87 dB (21.50 vs 13.63)
// flow over nearest at the midpoints, and its ghost share against delaunay's.
constexpr double kFlowMarginDb = 4.0;    // measured 7.68 dB (30.25 vs 22.57)
constexpr double kFlowGhostShare = 0.5;  // of delaunay's, at most; measured 0.30 (1.25 vs 4.14 %)
// flow against delaunay on the glossy relief scene: at most this much under it; measured +0.18
// dB (31.27 vs 31.09; before highlights were left to the blend, -7.55).
constexpr double kFlowReliefSlackDb = 0.1;
// nearfield with the package's depth map over nearfield on the proxy plane.
constexpr double kDepthMarginDb = 0.3;  // measured 0.80 dB (21.50 vs 20.70)

class RelightAccuracy : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    scene_ = new Scene(sample_scene(160, 120));
    auto plan = preset_plan("naemura2002");
    ASSERT_TRUE(plan.ok());
    plan_ = new CapturePlan(*plan);
    SynthOptions o;
    o.progress = false;
    ASSERT_TRUE(synth_package(*scene_, *plan_, *dir_ / "acc.vlight", o).ok());
    auto p = Package::open(*dir_ / "acc.vlight");
    ASSERT_TRUE(p.ok()) << p.message();
    package_ = new Package(std::move(*p));
    auto r = SynthRenderer::create(*scene_);
    ASSERT_TRUE(r.ok());
    truth_ = new SynthRenderer(std::move(*r));
  }
  static void TearDownTestSuite() {
    delete truth_;
    delete package_;
    delete plan_;
    delete scene_;
    delete dir_;
  }

  // "nearfield/plane": nearfield on the proxy plane, ignoring the package's depth map.
  static Relighter relighter(const std::string& method) {
    RelightOptions o;
    o.nearfield_depth = method != "nearfield/plane";
    o.method = *parse_method(method == "nearfield/plane" ? "nearfield" : method);
    auto r = Relighter::create(*package_, o);
    EXPECT_TRUE(r.ok());
    return std::move(*r);
  }

  // Held-out lights on the plane: midpoints of horizontally, vertically and diagonally
  // adjacent lights of each level of the grid.
  static std::vector<glm::dvec3> midpoints() {
    std::vector<glm::dvec3> m;
    for (double pitch : {0.18, 0.09})
      for (int y = 0; y < 7; ++y)
        for (int x = 0; x < 7; ++x) {
          const double x0 = (x - 3.5) * pitch, y0 = (y - 3.5) * pitch;
          m.push_back({x0 + pitch / 2, y0, 0.0});
          m.push_back({x0, y0 + pitch / 2, 0.0});
          m.push_back({x0 + pitch / 2, y0 + pitch / 2, 0.0});
        }
    // Every third one keeps the test quick (98 truth renders).
    std::vector<glm::dvec3> some;
    for (size_t i = 0; i < m.size(); i += 3) some.push_back(m[i]);
    return some;
  }

  static VirtualLight point_light(const glm::dvec3& p) {
    VirtualLight l;
    l.position = p;
    l.direction = {0, 0, 1};
    return l;
  }

  static TempDir* dir_;
  static Scene* scene_;
  static CapturePlan* plan_;
  static Package* package_;
  static SynthRenderer* truth_;
};
TempDir* RelightAccuracy::dir_ = nullptr;
Scene* RelightAccuracy::scene_ = nullptr;
CapturePlan* RelightAccuracy::plan_ = nullptr;
Package* RelightAccuracy::package_ = nullptr;
SynthRenderer* RelightAccuracy::truth_ = nullptr;

TEST_F(RelightAccuracy, AtAGridPointReproducesTheCapturedImage) {
  for (const char* m : {"nearest", "knn:4", "delaunay", "flow"}) {
    Relighter r = relighter(m);
    Image out;
    for (int i = 0; i < package_->size(); i += 9) {
      ASSERT_TRUE(r.render(point_light(plan_->positions[i]), &out).ok());
      Image captured = to_float(**package_->image(i));
      EXPECT_EQ(out.pixels, captured.pixels) << m << " light " << i;
      // And the captured image is the ground truth to half precision.
      Image truth = truth_->render(point_light(plan_->positions[i]));
      EXPECT_GT(psnr_linear(out, truth), 60.0) << m;
    }
  }
  // nearfield: each pixel's line to a light on the plane meets it at the light itself, so the
  // photograph comes back, to float rounding of the weights.
  Relighter r = relighter("nearfield");
  Image out;
  for (int i = 0; i < package_->size(); i += 9) {
    ASSERT_TRUE(r.render(point_light(plan_->positions[i]), &out).ok());
    Image captured = to_float(**package_->image(i));
    EXPECT_GT(psnr_linear(out, captured), 90.0) << "nearfield light " << i;
  }
}

TEST_F(RelightAccuracy, AtGridMidpointsInterpolationBeatsNearest) {
  const auto mids = midpoints();
  std::vector<Image> truth;
  for (const auto& p : mids) truth.push_back(truth_->render(point_light(p)));
  std::map<std::string, double> mean_psnr, worst_psnr;
  // The fitted models too (measured and printed; smooth bases cannot hold hard shadows).
  for (const char* m : {"nearest", "knn:4", "delaunay", "rbf", "nearfield", "ptm", "hsh:3"}) {
    Relighter r = relighter(m);
    Image out;
    double sum = 0, worst = 1e9;
    for (size_t i = 0; i < mids.size(); ++i) {
      ASSERT_TRUE(r.render(point_light(mids[i]), &out).ok());
      double p = psnr_srgb8(out, truth[i]);
      sum += p;
      worst = std::min(worst, p);
    }
    mean_psnr[m] = sum / mids.size();
    worst_psnr[m] = worst;
    std::printf("midpoints (%zu, 160x120): %-9s mean %.2f dB, worst %.2f dB (8-bit sRGB PSNR)\n",
                mids.size(), m, mean_psnr[m], worst);
  }
  // Measured on the sample scene at 160x120 (see README): the margins asserted here are below
  // the measured ones so that the test is stable, and far above zero so that it can fail.
  EXPECT_GT(mean_psnr["delaunay"], mean_psnr["nearest"] + kDelaunayMarginDb);
  EXPECT_GT(mean_psnr["knn:4"], mean_psnr["nearest"] + kKnnMarginDb);
}

// flow moves the shadows between captured lights: at the midpoints it beats nearest by more
// than any blend does, and shows at most half of delaunay's ghosts (eval::ghost_share, the lit
// and shadowed levels from the 4 captured images nearest each midpoint).
TEST_F(RelightAccuracy, AtGridMidpointsFlowMovesTheShadows) {
  const auto mids = midpoints();
  std::map<std::string, double> mean_psnr, ghost;
  Relighter methods[] = {relighter("nearest"), relighter("delaunay"), relighter("flow")};
  const char* names[] = {"nearest", "delaunay", "flow"};
  for (const glm::dvec3& q : mids) {
    const Image truth = truth_->render(point_light(q));
    std::vector<std::pair<double, int>> near;
    for (size_t i = 0; i < plan_->positions.size(); ++i)
      near.push_back({glm::length(plan_->positions[i] - q), int(i)});
    std::sort(near.begin(), near.end());
    Image lit, dark;
    for (int k = 0; k < 4; ++k) {
      const Image y = eval::luminance(to_float(**package_->image(near[size_t(k)].second)));
      if (k == 0) {
        lit = dark = y;
        continue;
      }
      for (size_t p = 0; p < y.pixels.size(); ++p) {
        lit.pixels[p] = std::max(lit.pixels[p], y.pixels[p]);
        dark.pixels[p] = std::min(dark.pixels[p], y.pixels[p]);
      }
    }
    for (int m = 0; m < 3; ++m) {
      Image out;
      ASSERT_TRUE(methods[m].render(point_light(q), &out).ok());
      for (float v : out.pixels) ASSERT_TRUE(std::isfinite(v)) << names[m];
      mean_psnr[names[m]] += psnr_srgb8(out, truth) / double(mids.size());
      ghost[names[m]] += eval::ghost_share(out, truth, lit, dark) / double(mids.size());
    }
  }
  for (const char* m : names)
    std::printf("midpoints (%zu, 160x120): %-9s mean %.2f dB, ghosts %.2f %% of the pixels\n",
                mids.size(), m, mean_psnr[m], 100 * ghost[m]);
  EXPECT_GT(mean_psnr["flow"], mean_psnr["nearest"] + kFlowMarginDb);
  EXPECT_LT(ghost["flow"], kFlowGhostShare * ghost["delaunay"]);
}

// The flashlight case: lights off the plane, between it and the object, with cones. The paper's
// whole-image selection uses the images around one plane point for every pixel; nearfield gives
// each pixel the captured light on its own line to the flashlight.
TEST_F(RelightAccuracy, OffThePlaneNearfieldBeatsTheWholeImageSelection) {
  std::vector<VirtualLight> queries;
  for (double z : {0.3, 0.6, 0.9})
    for (double y : {-0.15, 0.0, 0.15})
      for (double x : {-0.15, 0.0, 0.15}) {
        VirtualLight l;
        l.position = {x, y, z};
        l.direction = package_->manifest().domain.object_center - l.position;
        l.cone_half_angle_deg = 30.0;
        queries.push_back(l);
      }
  std::vector<Image> truth;
  for (const auto& q : queries) truth.push_back(truth_->render(q));
  std::map<std::string, double> mean_psnr;
  for (const char* m : {"nearest", "knn:4", "delaunay", "nearfield/plane", "nearfield"}) {
    Relighter r = relighter(m);
    Image out;
    double sum = 0, worst = 1e9;
    for (size_t i = 0; i < queries.size(); ++i) {
      ASSERT_TRUE(r.render(queries[i], &out).ok());
      const double p = psnr_srgb8(out, truth[i]);
      sum += p;
      worst = std::min(worst, p);
    }
    mean_psnr[m] = sum / queries.size();
    std::printf(
        "off-plane flashlight (%zu, z 0.3-0.9 m, cone 30 deg, 160x120): %-15s mean %.2f dB, worst "
        "%.2f dB\n",
        queries.size(), m, mean_psnr[m], worst);
  }
  EXPECT_GT(mean_psnr["nearfield"], mean_psnr["knn:4"] + kNearfieldMarginDb);
  // The synthetic package's depth map puts each pixel's surface point where it is.
  EXPECT_GT(mean_psnr["nearfield"], mean_psnr["nearfield/plane"] + kDepthMarginDb);
}

// Where flow once failed (issue 13; 23.54 dB against delaunay's 31.09): the relief scene, small
// glossy caps whose highlights change shape, not place, between dome lights 20-40 degrees
// apart. Highlights (above 1.5x a pixel's typical value) are left to the blend and a moved
// read is a ratio to the brightest of the three images, so flow is no worse than delaunay
// there. The 49-light dome, its 38 held-out directions, 256x256.
TEST(RelightAccuracyRelief, FlowLeavesGlossyHighlightsToTheBlend) {
  TempDir dir;
  auto scene = load_scene(std::filesystem::path(VLIGHT_SOURCE_DIR) / "samples/relief_scene.json");
  ASSERT_TRUE(scene.ok()) << scene.message();
  auto lights = preset_plan("dome"), queries = preset_plan("dome-queries");
  ASSERT_TRUE(lights.ok() && queries.ok());
  SynthOptions o;
  o.progress = false;
  ASSERT_TRUE(synth_package(*scene, *lights, dir / "relief.vlight", o).ok());
  ASSERT_TRUE(synth_package(*scene, *queries, dir / "truth.vlight", o).ok());
  auto prepared = prepare_package_flow(dir / "relief.vlight", 0);
  ASSERT_TRUE(prepared.ok()) << prepared.message();
  auto package = Package::open(dir / "relief.vlight");
  ASSERT_TRUE(package.ok()) << package.message();
  eval::EvalOptions e;
  e.methods = {"delaunay", "flow"};
  e.protocol = eval::Protocol::kTruthPackage;
  e.truth_package = dir / "truth.vlight";
  e.max_queries = 38;
  e.timing_runs = 1;
  e.progress = false;
  auto report = eval::evaluate(*package, e);
  ASSERT_TRUE(report.ok()) << report.message();
  ASSERT_EQ(report->methods.size(), 2u);
  const double delaunay = report->methods[0].mean.psnr_srgb8_db,
               flow = report->methods[1].mean.psnr_srgb8_db;
  std::printf("relief scene (38 held-out, 256x256): delaunay %.2f dB, flow %.2f dB\n", delaunay,
              flow);
  EXPECT_GT(flow, delaunay - kFlowReliefSlackDb);
}

}  // namespace
}  // namespace vlight::test
