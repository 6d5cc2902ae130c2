// The dome benchmark: dome plans of directions (rings + zenith), their held-out queries, plan
// files with directions, the embedded dome scene and distant lights in the renderer.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include "test_support.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/capture/synth.h"
#include "vlight/lightfield/image.h"

namespace vlight::capture {
namespace {

constexpr double kPi = 3.14159265358979323846;

double elevation_deg(const glm::dvec3& d) { return std::asin(-d.z) * 180.0 / kPi; }
// Counter-clockwise from +x as the camera sees it (rig y is down), in [0, 360).
double azimuth_deg(const glm::dvec3& d) {
  const double a = std::atan2(-d.y, d.x) * 180.0 / kPi;
  return a < 0.0 ? a + 360.0 : a;
}
double angle_deg(const glm::dvec3& a, const glm::dvec3& b) {
  return std::acos(std::clamp(glm::dot(a, b), -1.0, 1.0)) * 180.0 / kPi;
}
// Lights of a plan by elevation rounded to 1e-6 degrees.
std::map<long long, std::vector<glm::dvec3>> by_elevation(const std::vector<glm::dvec3>& dirs) {
  std::map<long long, std::vector<glm::dvec3>> rings;
  for (const auto& d : dirs) rings[std::llround(elevation_deg(d) * 1e6)].push_back(d);
  return rings;
}

void write_text(const std::filesystem::path& file, const std::string& text) {
  std::ofstream(file) << text;
}

TEST(Dome, DefaultPresetHas49LightsInFourRingsAndTheZenith) {
  auto plan = preset_plan("dome");
  ASSERT_TRUE(plan.ok()) << plan.message();
  EXPECT_TRUE(plan->directional());
  EXPECT_TRUE(plan->positions.empty());
  ASSERT_EQ(plan->size(), 49u);
  EXPECT_EQ(plan->source, "dome:10x18,30x12,50x10,70x8");
  for (const auto& d : plan->directions) EXPECT_NEAR(glm::length(d), 1.0, 1e-12);
  const auto rings = by_elevation(plan->directions);
  const std::map<long long, size_t> expected = {
      {10'000'000, 18}, {30'000'000, 12}, {50'000'000, 10}, {70'000'000, 8}, {90'000'000, 1}};
  ASSERT_EQ(rings.size(), expected.size());
  for (const auto& [e, n] : expected) {
    ASSERT_TRUE(rings.count(e)) << e;
    EXPECT_EQ(rings.at(e).size(), n) << e;
  }
  EXPECT_EQ(plan->directions.back(), glm::dvec3(0.0, 0.0, -1.0));  // the zenith, last
  // Captured from the lowest ring up; even azimuths, each ring offset half a step from the one
  // below: 10 deg from 0, 30 deg from 15 (half of 30), 50 deg from 0, 70 deg from 22.5.
  EXPECT_NEAR(elevation_deg(plan->directions[0]), 10.0, 1e-9);
  const double first_azimuth[] = {0.0, 15.0, 0.0, 22.5};
  const int counts[] = {18, 12, 10, 8};
  size_t at = 0;
  for (int k = 0; k < 4; ++k) {
    for (int j = 0; j < counts[k]; ++j) {
      const double want = std::fmod(first_azimuth[k] + j * 360.0 / counts[k], 360.0);
      EXPECT_NEAR(azimuth_deg(plan->directions[at + size_t(j)]), want, 1e-9) << k << " " << j;
    }
    at += size_t(counts[k]);
  }
  // The zenith is towards the camera: a light of elevation 90 stands on the camera's side.
  EXPECT_LT(dome_direction(45.0, 0.0).z, 0.0);
  EXPECT_GT(dome_direction(0.0, 0.0).x, 0.99);
  EXPECT_LT(dome_direction(0.0, 90.0).y, -0.99);  // azimuth 90: image-up (rig -y)
}

TEST(Dome, CustomSpecAnyOrderAndLimits) {
  auto plan = preset_plan("dome:60x3, 20x4");
  ASSERT_TRUE(plan.ok()) << plan.message();
  EXPECT_EQ(plan->size(), 8u);
  EXPECT_EQ(plan->source, "dome:20x4,60x3");  // sorted: the lowest ring first
  EXPECT_NEAR(elevation_deg(plan->directions[0]), 20.0, 1e-9);
  auto odd = preset_plan("dome:12.5x5");
  ASSERT_TRUE(odd.ok()) << odd.message();
  EXPECT_EQ(odd->source, "dome:12.5x5");
  EXPECT_EQ(odd->size(), 6u);
  // 255 ring lights + the zenith = 256, the limit.
  EXPECT_TRUE(preset_plan("dome:10x200,20x55").ok());
  EXPECT_TRUE(preset_plan("dome:45x1").ok());
  // The source reads back as the same rings (eval recovers the dome from the manifest).
  auto rings = parse_dome_rings(plan->source.substr(5));
  ASSERT_TRUE(rings.ok()) << rings.message();
  ASSERT_EQ(rings->size(), 2u);
  EXPECT_EQ((*rings)[0].elevation_deg, 20.0);
  EXPECT_EQ((*rings)[1].count, 3);
}

TEST(Dome, BadSpecsAreOneLineErrorsNamingTheToken) {
  struct Case {
    std::string preset, expect;
  };
  const Case cases[] = {
      {"dome:", "empty"},
      {"dome:0x8", "token 0 \"0x8\": elevation must be in (0, 90)"},
      {"dome:90x8", "token 0 \"90x8\""},
      {"dome:-10x8", "token 0"},
      {"dome:nanx8", "token 0"},
      {"dome:30x0", "token 0 \"30x0\": count must be in 1..360"},
      {"dome:30x361", "token 0"},
      {"dome:30", "token 0 \"30\": expected ELEVATIONxCOUNT"},
      {"dome:abcx3", "token 0 \"abcx3\": elevation must be a number"},
      {"dome:30x3.5", "token 0 \"30x3.5\": count must be an integer"},
      {"dome:30x8,45x", "token 1 \"45x\""},
      {"dome:30x8,30x4", "token 1 \"30x4\": a ring at this elevation is already given"},
      {"dome:10x200,20x56", "token 1 \"20x56\": more than 256 lights"},
      {"dome:30x8,", "token 1 \"\": empty"},
      {"dome:30x8,,40x4", "token 1"},
      {"dome-queries:95x3", "token 0 \"95x3\""},
      {"domes", "unknown preset \"domes\""},
  };
  for (const Case& c : cases) {
    auto r = preset_plan(c.preset);
    ASSERT_FALSE(r.ok()) << c.preset;
    EXPECT_NE(r.message().find(c.expect), std::string::npos) << c.preset << ": " << r.message();
    EXPECT_EQ(r.message().find('\n'), std::string::npos) << r.message();
  }
  auto unknown = preset_plan("nope");
  ASSERT_FALSE(unknown.ok());
  EXPECT_NE(unknown.message().find("naemura2002, dome[:"), std::string::npos) << unknown.message();
  // The same limits for rings given in code.
  EXPECT_FALSE(make_dome_plan({}).ok());
  EXPECT_FALSE(make_dome_plan({{90.0, 4}}).ok());
  EXPECT_FALSE(make_dome_plan({{30.0, 0}}).ok());
  EXPECT_FALSE(make_dome_plan({{30.0, 4}, {30.0, 5}}).ok());
  EXPECT_FALSE(make_dome_plan({{std::nan(""), 4}}).ok());
  EXPECT_FALSE(dome_between_rings({{30.0, 300}, {60.0, 300}}).ok());
}

TEST(Dome, QueriesLieBetweenTheRingsAndAwayFromEveryLight) {
  const std::vector<DomeRing> rings = {{10, 18}, {30, 12}, {50, 10}, {70, 8}};
  auto queries = dome_between_rings(rings);
  ASSERT_TRUE(queries.ok()) << queries.message();
  auto plan = make_dome_plan(rings);
  ASSERT_TRUE(plan.ok());
  // min(18, 12) + min(12, 10) + min(10, 8) + 8 (between 70 and the zenith).
  ASSERT_EQ(queries->size(), 12u + 10u + 8u + 8u);
  const double bounds[][2] = {{10, 30}, {30, 50}, {50, 70}, {70, 90}};
  const int counts[] = {12, 10, 8, 8};
  size_t at = 0;
  double nearest_deg = 180.0, azimuth_gap_deg = 360.0;
  for (int k = 0; k < 4; ++k) {
    for (int j = 0; j < counts[k]; ++j) {
      const glm::dvec3& q = (*queries)[at + size_t(j)];
      EXPECT_NEAR(glm::length(q), 1.0, 1e-12);
      const double e = elevation_deg(q);
      EXPECT_GT(e, bounds[k][0] + 1.0) << k;  // strictly between the two rings
      EXPECT_LT(e, bounds[k][1] - 1.0) << k;
      EXPECT_NEAR(e, 0.5 * (bounds[k][0] + bounds[k][1]), 1e-9);
      for (const auto& l : plan->directions) {
        nearest_deg = std::min(nearest_deg, angle_deg(q, l));
        // Azimuths offset from the lights of both neighbouring rings (not the zenith's).
        const double el = elevation_deg(l);
        if (std::abs(el - bounds[k][0]) < 1e-6 || (std::abs(el - bounds[k][1]) < 1e-6 && k < 3)) {
          double gap = std::abs(azimuth_deg(q) - azimuth_deg(l));
          gap = std::min(gap, 360.0 - gap);
          azimuth_gap_deg = std::min(azimuth_gap_deg, gap);
        }
      }
    }
    at += size_t(counts[k]);
  }
  // Every query is at least the half ring gap (10 degrees) from every light.
  EXPECT_GE(nearest_deg, 10.0 - 1e-9);
  EXPECT_GE(azimuth_gap_deg, 2.5) << "queries share an azimuth with a neighbouring ring's light";

  auto preset = preset_plan("dome-queries");
  ASSERT_TRUE(preset.ok()) << preset.message();
  EXPECT_TRUE(preset->directional());
  EXPECT_EQ(preset->directions, *queries);
  EXPECT_EQ(preset->source, "dome-queries:10x18,30x12,50x10,70x8");
  auto custom = preset_plan("dome-queries:20x4,60x3");
  ASSERT_TRUE(custom.ok()) << custom.message();
  EXPECT_EQ(custom->size(), 3u + 3u);
}

TEST(Dome, PlanFileRoundTripWithDirections) {
  test::TempDir dir;
  auto plan = preset_plan("dome");
  ASSERT_TRUE(plan.ok());
  const auto file = dir / "dome.json";
  Status st = write_plan(file, *plan);
  ASSERT_TRUE(st.ok()) << st.message();
  std::ifstream in(file);
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_NE(text.find("\"direction\""), std::string::npos);
  EXPECT_EQ(text.find("\"position\""), std::string::npos);
  auto back = read_plan(file);
  ASSERT_TRUE(back.ok()) << back.message();
  EXPECT_TRUE(back->positions.empty());
  EXPECT_EQ(back->directions, plan->directions);           // exact
  EXPECT_EQ(back->source, "dome:10x18,30x12,50x10,70x8");  // the preset, kept in the file

  // Travel on a 1 m dome: the sum of the angles between successive lights.
  double travel = 0.0;
  for (size_t i = 1; i < plan->directions.size(); ++i)
    travel += angle_deg(plan->directions[i], plan->directions[i - 1]) * kPi / 180.0;
  EXPECT_NEAR(travel_length_m(*plan), travel, 1e-9);
  EXPECT_GT(travel, 2.0 * kPi);  // at least once round the lowest ring

  // The dome seen from the camera.
  const auto png = dir / "dome.png";
  st = draw_plan(png, *plan, 200);
  ASSERT_TRUE(st.ok()) << st.message();
  auto header = lightfield::read_image_header(png);
  ASSERT_TRUE(header.ok()) << header.message();
  EXPECT_EQ(header->width, 200);

  // Writing refuses what reading would.
  CapturePlan both = *plan;
  both.positions = {{0, 0, 0}};
  st = write_plan(dir / "both.json", both);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("both positions and directions"), std::string::npos);
  CapturePlan longer;
  longer.directions = {{0, 0, -2}};
  st = write_plan(dir / "long.json", longer);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("lights[0].direction: not a unit vector"), std::string::npos)
      << st.message();
  longer.directions = {{0, std::nan(""), -1}};
  EXPECT_FALSE(write_plan(dir / "nan.json", longer).ok());
  EXPECT_FALSE(std::filesystem::exists(dir / "long.json"));
}

TEST(Dome, RejectsBadDirectionsInPlanFiles) {
  test::TempDir dir;
  const std::string head = R"({"format": "vlight.plan", "version": 1, "lights": [)";
  struct Case {
    std::string lights, expect;
  };
  const Case cases[] = {
      {R"({"id": 0, "position": [0, 0, 0]}, {"id": 1, "direction": [0, 0, -1]})",
       "lights[1]: has \"direction\" but lights[0] has \"position\""},
      {R"({"id": 0, "direction": [0, 0, -1]}, {"id": 1, "position": [0, 0, 0]})",
       "lights[1]: has \"position\" but lights[0] has \"direction\""},
      {R"({"id": 0, "direction": [0, 0, -1]}, {"id": 1})", "lights[1].direction: missing"},
      {R"({"id": 0, "direction": [0, 0, -1], "position": [0, 0, 0]})",
       "lights[0]: has both \"position\" and \"direction\""},
      {R"({"id": 0, "direction": [0, 0, -2]})",
       "lights[0].direction: not a unit vector (length 2)"},
      {R"({"id": 0, "direction": [0, 0, 0]})", "lights[0].direction: not a unit vector"},
      {R"({"id": 0, "direction": [0, NaN, -1]})", "lights[0].direction[1]: not a finite number"},
      {R"({"id": 0, "direction": [0, 1e999, -1]})", "1e999"},  // the JSON parser's words
      {R"({"id": 0, "direction": [0, "a", -1]})", "lights[0].direction[1]: not a number"},
      {R"({"id": 0, "direction": [0, -1]})", "lights[0].direction"},
      {R"({"id": 0, "direction": null})", "lights[0].direction"},
      {R"({"id": 0, "direction": [0, 0, -1]}, {"id": 1, "direction": [0, 0, -1]})",
       "lights[1].direction: duplicates lights[0]"},
  };
  for (const Case& c : cases) {
    const auto file = dir / "plan.json";
    write_text(file, head + c.lights + "]}");
    auto r = read_plan(file);
    ASSERT_FALSE(r.ok()) << c.lights;
    EXPECT_NE(r.message().find(c.expect), std::string::npos) << r.message();
    EXPECT_EQ(r.message().rfind(file.string() + ": ", 0), 0u) << r.message();
    EXPECT_EQ(r.message().find('\n'), std::string::npos) << r.message();
  }
  // Unit to 1e-6 is accepted (as written by hand to 7 digits).
  write_text(dir / "ok.json", head + R"({"id": 0, "direction": [0.6, 0, -0.8000001]}]})");
  auto ok = read_plan(dir / "ok.json");
  ASSERT_TRUE(ok.ok()) << ok.message();
  EXPECT_TRUE(ok->directional());
  EXPECT_EQ(ok->source, "ok.json");  // no "source": the file's name
}

TEST(Dome, DomeSceneIsEmbedded) {
  const Scene s = dome_scene();
  EXPECT_TRUE(s.source.empty());
  EXPECT_EQ(s.embedded, "dome");
  EXPECT_EQ(scene_file_name(s), "dome_scene.json (embedded)");
  EXPECT_EQ(s.camera.width, 256);
  EXPECT_EQ(s.camera.height, 256);
  bool glossy = false;
  int diffuse = 0, spheres = 0, boxes = 0, planes = 0;
  for (const auto& m : s.materials) {
    glossy = glossy || (m.specular.x > 0.0 && m.shininess >= 30 && m.shininess <= 80);
    diffuse += m.specular == glm::dvec3(0.0);
  }
  for (const auto& sh : s.shapes) {
    spheres += sh.kind == Shape::Kind::kSphere;
    boxes += sh.kind == Shape::Kind::kBox;
    planes += sh.kind == Shape::Kind::kPlane;
  }
  EXPECT_TRUE(glossy);
  EXPECT_GE(diffuse, 3);
  EXPECT_GE(spheres, 2);
  EXPECT_GE(boxes, 2);
  EXPECT_EQ(planes, 1);
  auto from_file = load_scene(std::filesystem::path(VLIGHT_SOURCE_DIR) / "samples/dome_scene.json");
  ASSERT_TRUE(from_file.ok()) << from_file.message();
  EXPECT_EQ(from_file->shapes.size(), s.shapes.size());
  EXPECT_EQ(from_file->camera.fy, s.camera.fy);
  const Scene small = dome_scene(64, 64);
  EXPECT_EQ(small.camera.width, 64);
  EXPECT_NEAR(small.camera.fy / 64, s.camera.fy / 256, 1e-12);

  // The command line's names for the embedded scenes.
  auto dome = load_scene_or_embedded("dome");
  ASSERT_TRUE(dome.ok());
  EXPECT_EQ(dome->embedded, "dome");
  auto sample = load_scene_or_embedded("sample");
  ASSERT_TRUE(sample.ok());
  EXPECT_EQ(sample->embedded, "sample");
  EXPECT_EQ(scene_file_name(*sample), "sample_scene.json (embedded)");
  EXPECT_FALSE(load_scene_or_embedded("/nonexistent/dome.json").ok());
  EXPECT_FALSE(load_scene_or_embedded("").ok());
}

// A square plate facing the camera at `distance_m`, wide enough to fill a wide view.
Scene plate_scene(int size, double distance_m, double fov_y_deg) {
  Scene s;
  s.camera = lightfield::Camera::from_fov(size, size, fov_y_deg);
  s.light_intensity = 10.0;
  s.object_center = {0, 0, distance_m};
  s.materials.push_back({"grey", glm::dvec3(0.5), glm::dvec3(0.0), 50.0});
  Shape plane;
  plane.kind = Shape::Kind::kPlane;
  plane.center = {0, 0, distance_m};
  plane.normal = {0, 0, -1};
  plane.u_axis = {1, 0, 0};
  plane.size = {50, 50, 0};
  s.shapes.push_back(plane);
  return s;
}

TEST(Dome, DistantLightHasNoFalloffAcrossTheObject) {
  // A 60 degree view of a plate 2 m away: a point light at the camera would fall off by
  // cos^3 (0.65 at the corners); a distant light from the zenith lights it uniformly.
  auto r = SynthRenderer::create(plate_scene(33, 2.0, 60.0));
  ASSERT_TRUE(r.ok()) << r.message();
  const auto im = r->render_distant({0, 0, -1}, glm::dvec3(1.0));
  const double expected = 0.5 / kPi * 10.0;  // albedo / pi x irradiance (light_intensity at 1 m)
  for (float v : im.pixels) ASSERT_NEAR(v, expected, 1e-3 * expected);
  // Lambert's cosine at elevation 30 degrees; colour scales per channel; any length of direction.
  const auto low = r->render_distant(2.0 * dome_direction(30.0, 45.0), {1.0, 0.5, 0.25});
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(low.at(5, 20, c),
                expected * 0.5 *
                    (c == 0   ? 1.0
                     : c == 1 ? 0.5
                              : 0.25),
                1e-4 * expected);
  // A far point light with its intensity scaled by R^2 tends to the distant light.
  const double far_m = 1e4;
  lightfield::VirtualLight far;
  far.position = glm::dvec3(0, 0, 2.0) + far_m * dome_direction(30.0, 45.0);
  far.intensity = glm::dvec3(far_m * far_m);
  const auto point = r->render(far);
  const auto distant = r->render_distant(dome_direction(30.0, 45.0), glm::dvec3(1.0));
  for (size_t k = 0; k < point.pixels.size(); ++k)
    ASSERT_NEAR(point.pixels[k], distant.pixels[k], 1e-3 * distant.pixels[k]) << k;
  // A light from behind the plate, a zero or non-finite direction: black, never NaN.
  for (const glm::dvec3& d : {glm::dvec3(0, 0, 1), glm::dvec3(0.0), glm::dvec3(std::nan(""), 0, 0)})
    for (float v : r->render_distant(d, glm::dvec3(1.0)).pixels) ASSERT_EQ(v, 0.0f);
  for (float v : r->render_distant({0, 0, -1}, {std::nan(""), -1.0, 1e300}).pixels)
    ASSERT_TRUE(std::isfinite(v) && v >= 0.0f);
}

TEST(Dome, DomeSceneCastsShadowsAtLowElevations) {
  auto r = SynthRenderer::create(dome_scene(64, 64));
  ASSERT_TRUE(r.ok()) << r.message();
  auto dark_pixels = [&](double elevation) {
    const auto im = r->render_distant(dome_direction(elevation, 200.0), glm::dvec3(1.0));
    int dark = 0;
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x) dark += im.at(x, y, 1) < 1e-6f;
    return dark;
  };
  const int low = dark_pixels(10.0), zenith = dark_pixels(89.0);
  EXPECT_GT(low, 64 * 64 / 20);  // long shadows of the pillar and the block
  EXPECT_LT(zenith, low / 4);
  // The object fills the frame: every pixel sees the plate or its relief.
  const auto amb = r->render_ambient(1.0);
  for (float v : amb.pixels) ASSERT_GT(v, 0.0f);
}

}  // namespace
}  // namespace vlight::capture
