// Light calibration from glossy spheres (issue 16), measured against the synthetic capture's
// true lights: the dome with one sphere (directions) and the paper's planar plan with two
// (positions), then a package ingested with the calibrated lights against one with the true.
#include "vlight/capture/calibrate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>

#include "test_support.h"
#include "vlight/capture/ingest.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/capture/synth.h"
#include "vlight/eval/evaluate.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/package.h"

namespace vlight::capture {
namespace {
namespace fs = std::filesystem;

Scene scene(const char* file) {
  auto s = load_scene(fs::path(VLIGHT_SOURCE_DIR) / "samples" / file);
  EXPECT_TRUE(s.ok()) << s.message();
  return *s;
}

double angle_deg(const glm::dvec3& a, const glm::dvec3& b) {
  return std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b)) * 180.0 / M_PI;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

// The photographs of `scene` under `plan` as EXR files in `folder` (NNN.exr, plan order).
std::vector<fs::path> photograph(const Scene& scene, const CapturePlan& plan,
                                 const fs::path& folder) {
  auto r = SynthRenderer::create(scene);
  EXPECT_TRUE(r.ok());
  fs::create_directories(folder);
  std::vector<fs::path> files;
  for (size_t i = 0; i < plan.size(); ++i) {
    lightfield::Image img;
    if (plan.directional()) {
      img = r->render_distant(plan.directions[i], glm::dvec3(1.0));
    } else {
      lightfield::VirtualLight l;
      l.position = plan.positions[i];
      l.direction = scene.object_center - l.position;
      img = r->render(l);
    }
    char name[32];
    std::snprintf(name, sizeof name, "%03zu.exr", i);
    files.push_back(folder / name);
    EXPECT_TRUE(lightfield::write_exr(files.back(), img).ok());
  }
  return files;
}

TEST(Calibrate, DirectionsFromOneSphereOnTheDome) {
  test::TempDir dir;
  const Scene s = scene("dome_calibration_scene.json");
  const CapturePlan plan = *preset_plan("dome");
  const auto files = photograph(s, plan, dir / "photos");
  CalibrateOptions o;
  o.camera = s.camera;
  o.progress = false;
  o.skip_bad = true;
  auto cal = calibrate(files, o);
  ASSERT_TRUE(cal.ok()) << cal.message();
  ASSERT_EQ(cal->spheres.size(), 1u);
  std::vector<double> err;
  for (const auto& l : cal->lights) {
    const int i = std::stoi(l.file.substr(0, 3));
    err.push_back(angle_deg(l.direction, plan.directions[size_t(i)]));
    if (err.back() > 0.5)
      std::printf("light %d est %.4f %.4f %.4f true %.4f %.4f %.4f hl %.2f %.2f\n", i,
                  l.direction.x, l.direction.y, l.direction.z, plan.directions[size_t(i)].x,
                  plan.directions[size_t(i)].y, plan.directions[size_t(i)].z, l.highlights[0]->x,
                  l.highlights[0]->y);
  }
  for (const auto& r : cal->rejected)
    std::printf("rejected %s: %s\n", r.file.c_str(), r.reason.c_str());
  const double med = median(err), worst = *std::max_element(err.begin(), err.end());
  std::printf(
      "dome: sphere (%.3f, %.3f) r %.3f px, edge rms %.3f px; %zu lights, median %.3f deg, worst "
      "%.3f deg\n",
      cal->spheres[0].outline.center.x, cal->spheres[0].outline.center.y,
      cal->spheres[0].outline.radius, cal->spheres[0].edge_rms_px, err.size(), med, worst);
  EXPECT_LE(med, 0.3);
  EXPECT_LE(worst, 1.0);
  EXPECT_GE(cal->lights.size(), 45u);  // 4 of 49 shadowed by the relief, each with its reason
  EXPECT_EQ(cal->lights.size() + cal->rejected.size(), 49u);
}

TEST(Calibrate, PositionsFromTwoSpheresUnderThePapersPlan) {
  test::TempDir dir;
  const Scene s = scene("calibration_scene.json");
  const CapturePlan plan = *preset_plan("naemura2002");
  const auto files = photograph(s, plan, dir / "photos");
  CalibrateOptions o;
  o.camera = s.camera;
  o.sphere_radius_m = 0.04;
  o.progress = false;
  o.skip_bad = true;
  auto cal = calibrate(files, o);
  ASSERT_TRUE(cal.ok()) << cal.message();
  ASSERT_EQ(cal->spheres.size(), 2u);
  for (const auto& sp : cal->spheres)
    std::printf("sphere (%.3f, %.3f) r %.3f px rms %.3f, centre %.4f %.4f %.4f\n",
                sp.outline.center.x, sp.outline.center.y, sp.outline.radius, sp.edge_rms_px,
                sp.center_rig->x, sp.center_rig->y, sp.center_rig->z);
  for (const auto& r : cal->rejected)
    std::printf("rejected %s: %s\n", r.file.c_str(), r.reason.c_str());
  std::vector<double> err;
  for (const auto& l : cal->lights) {
    const int i = std::stoi(l.file.substr(0, 3));
    ASSERT_TRUE(l.position);
    err.push_back(glm::length(*l.position - plan.positions[size_t(i)]));
  }
  const double med = median(err), worst = *std::max_element(err.begin(), err.end());
  std::printf("planar: %zu lights, median %.4f m, worst %.4f m; plane z %.4f, rms %.4f\n",
              err.size(), med, worst, cal->plane->distance_m, cal->plane->rms_m);
  EXPECT_EQ(cal->lights.size(), 128u);  // none rejected
  EXPECT_LE(med, 0.01);
  EXPECT_LE(worst, 0.03);
  EXPECT_LE(std::abs(cal->plane->distance_m), 0.01);  // the plan's plane is Z = 0
  EXPECT_GT(cal->plane->normal.z, 0.9999);

  // End to end: the photographs ingested with the calibrated lights relight (leave-one-out,
  // delaunay) as they do with the true ones.
  std::string csv = "file,x,y,z\n";
  for (size_t i = 0; i < files.size(); ++i) {
    char row[160];
    std::snprintf(row, sizeof row, "%s,%.9g,%.9g,%.9g\n", files[i].filename().c_str(),
                  plan.positions[i].x, plan.positions[i].y, plan.positions[i].z);
    csv += row;
  }
  ASSERT_TRUE(lightfield::write_file_atomic(dir / "true.csv", csv).ok());
  IngestOptions in;
  in.folder = dir / "photos";
  in.colorspace = "linear";
  in.progress = false;
  IngestOptions with_true = in, with_calibrated = in;
  with_true.csv = dir / "true.csv";
  for (const auto& l : cal->lights) with_calibrated.lights.push_back({l.file, *l.position});
  ASSERT_TRUE(ingest(with_true, dir / "true.vlight").ok());
  auto done = ingest(with_calibrated, dir / "calibrated.vlight");
  ASSERT_TRUE(done.ok()) << done.message();
  double psnr[2];
  for (int k = 0; k < 2; ++k) {
    auto pkg = lightfield::Package::open(dir / (k == 0 ? "true.vlight" : "calibrated.vlight"));
    ASSERT_TRUE(pkg.ok()) << pkg.message();
    eval::EvalOptions eo;
    eo.methods = {"delaunay"};
    eo.progress = false;
    eo.timing_runs = 1;
    auto report = eval::evaluate(*pkg, eo);
    ASSERT_TRUE(report.ok()) << report.message();
    psnr[k] = report->methods[0].mean.psnr_srgb8_db;
  }
  std::printf("leave-one-out delaunay: true lights %.2f dB, calibrated %.2f dB\n", psnr[0],
              psnr[1]);
  EXPECT_LE(std::abs(psnr[1] - psnr[0]), 0.5);
}

}  // namespace
}  // namespace vlight::capture
