// The dome benchmark (issue 12): 49 distant lights (rings at 10/30/50/70 degrees + the zenith),
// 38 held-out directions between the rings rendered as a truth package, two scenes:
// samples/dome_scene.json (tall relief: long hard cast shadows, a glossy sphere) and
// samples/relief_scene.json (a field of shallow caps, two glossy materials). Every figure is
// 8-bit sRGB PSNR over the 38 held-out directions, 256x256; thresholds are the measured values
// less a margin (README "Accuracy").
#include <gtest/gtest.h>

#include <cstdio>
#include <map>

#include "test_support.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/capture/synth.h"
#include "vlight/eval/evaluate.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

// Each method's 8-bit sRGB PSNR; `ghosts` gets each one's ghost share.
std::map<std::string, double> dome_figures(const std::string& scene_file, const TempDir& dir,
                                           std::map<std::string, double>* ghosts_out = nullptr) {
  std::map<std::string, double> ghosts_own;
  std::map<std::string, double>& ghosts = ghosts_out ? *ghosts_out : ghosts_own;
  std::map<std::string, double> out;
  auto scene = capture::load_scene(std::filesystem::path(VLIGHT_SOURCE_DIR) / scene_file);
  EXPECT_TRUE(scene.ok()) << scene.message();
  if (!scene) return out;
  auto rings = capture::parse_dome_rings(capture::kDefaultDomeSpec);
  auto plan = capture::make_dome_plan(*rings);
  auto queries = capture::dome_between_rings(*rings);
  EXPECT_TRUE(plan.ok() && queries.ok());
  capture::CapturePlan truth_plan;
  truth_plan.directions = *queries;
  truth_plan.source = "dome-queries";
  capture::SynthOptions so;
  so.progress = false;
  EXPECT_TRUE(capture::synth_package(*scene, *plan, dir / "dome.vlight", so).ok());
  EXPECT_TRUE(capture::synth_package(*scene, truth_plan, dir / "truth.vlight", so).ok());
  auto pkg = Package::open(dir / "dome.vlight");
  EXPECT_TRUE(pkg.ok());
  if (!pkg) return out;
  eval::EvalOptions o;
  o.protocol = eval::Protocol::kTruthPackage;
  o.truth_package = dir / "truth.vlight";
  o.methods = {"delaunay",  "delaunay@display", "kernel",
               "kernel:24", "kernel@linear",    "depth-shadows"};
  o.max_queries = 100;
  o.timing_runs = 1;
  o.progress = false;
  auto report = eval::evaluate(*pkg, o);
  EXPECT_TRUE(report.ok()) << report.message();
  if (!report) return out;
  EXPECT_EQ(report->queries.size(), 38u);
  for (const auto& m : report->methods) {
    EXPECT_TRUE(m.error.empty()) << m.method << ": " << m.error;
    out[m.method] = m.mean.psnr_srgb8_db;
    if (m.ghost) ghosts[m.method] = *m.ghost;
    std::printf("%s: %-18s %.2f dB (8-bit sRGB)\n", scene_file.c_str(), m.method.c_str(),
                m.mean.psnr_srgb8_db);
  }
  return out;
}

// Measured: delaunay 20.37, delaunay@display 21.04, kernel 20.76, kernel:24 20.71 (planes of
// the images rather than of the frames: 20.64), kernel@linear 20.41. Hard shadows 20 degrees
// apart cannot be interpolated by any blend: kernel gains only 0.4 dB here. depth-shadows, whose
// shadows come from the depth map, 23.74 (+3.37; ghosts 1.99 % against delaunay's 7.17 %; this
// scene and the pebble were its tuning).
TEST(DomeBenchmark, TallReliefWithHardShadows) {
  TempDir dir;
  std::map<std::string, double> ghosts;
  auto f = dome_figures("samples/dome_scene.json", dir, &ghosts);
  ASSERT_EQ(f.size(), 6u);
  EXPECT_GT(f["depth-shadows"], f["delaunay"] + 2.8);
  EXPECT_LT(ghosts["depth-shadows"], 0.4 * ghosts["delaunay"]);
  EXPECT_GT(f["kernel"], f["delaunay"] + 0.2);
  EXPECT_GT(f["kernel:24"], f["kernel"] - 0.3);  // the compression figure holds here
  EXPECT_GT(f["kernel"], f["kernel@linear"] + 0.2);
  EXPECT_GT(f["delaunay@display"], f["delaunay"] + 0.4);
}

// Measured: delaunay 31.09, delaunay@display 30.89, kernel 33.79, kernel:24 32.35, kernel@linear
// 30.75. kernel is +2.7 dB over delaunay; 24 planes lose 1.44 dB of it here (the glossy
// highlights are not of low rank over 49 lights; planes of the images rather than of the frames
// between the lights lost 2.84). depth-shadows 31.09: shallow caps cast
// no shadow it judges, so it is delaunay (held out: not tuned on).
TEST(DomeBenchmark, ShallowReliefWithGloss) {
  TempDir dir;
  auto f = dome_figures("samples/relief_scene.json", dir);
  ASSERT_EQ(f.size(), 6u);
  EXPECT_GT(f["depth-shadows"], f["delaunay"] - 0.1);
  EXPECT_GT(f["kernel"], f["delaunay"] + 2.0);
  EXPECT_GT(f["kernel"], f["kernel@linear"] + 2.0);
  EXPECT_GT(f["kernel:24"], f["kernel"] - 1.8);
  EXPECT_GT(f["kernel:24"], f["delaunay"] + 0.9);
}

}  // namespace
}  // namespace vlight::test
