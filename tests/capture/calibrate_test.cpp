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
  {  // debug: the true mirror points' pixels against the highlights found
    const glm::dvec3 C[2] = {{-0.27, -0.12, 1.75}, {0.27, -0.12, 1.75}};
    std::vector<double> px_err[2], dir_err;
    for (const auto& l : cal->lights) {
      const int i = std::stoi(l.file.substr(0, 3));
      const glm::dvec3 X = plan.positions[size_t(i)];
      for (int k = 0; k < 2; ++k) {
        glm::dvec3 n = glm::normalize(-C[k]);
        glm::dvec3 P;
        for (int it = 0; it < 50; ++it) {
          P = C[k] + 0.04 * n;
          n = glm::normalize(glm::normalize(X - P) + glm::normalize(-P));
        }
        glm::dvec2 px;
        s.camera.project(P, &px);
        px_err[k].push_back(glm::length(px - *l.highlights[size_t(k)]));
        if (i == 5 || i == 70)
          std::printf("light %d sphere %d true %.3f %.3f found %.3f %.3f\n", i, k, px.x, px.y,
                      l.highlights[size_t(k)]->x, l.highlights[size_t(k)]->y);
      }
    }
    std::printf("highlight px error: median %.3f %.3f, worst %.3f %.3f\n", median(px_err[0]),
                median(px_err[1]), *std::max_element(px_err[0].begin(), px_err[0].end()),
                *std::max_element(px_err[1].begin(), px_err[1].end()));
  }
  const double med = median(err), worst = *std::max_element(err.begin(), err.end());
  std::printf("planar: %zu lights, median %.4f m, worst %.4f m; plane z %.4f, rms %.4f\n",
              err.size(), med, worst, cal->plane->distance_m, cal->plane->rms_m);
  EXPECT_LE(med, 0.01);
  EXPECT_LE(worst, 0.03);
}

}  // namespace
}  // namespace vlight::capture
