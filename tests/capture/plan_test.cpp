// Capture planning: grids, the paper's preset, serpentine order, plan files and drawings.
#include "vlight/capture/plan.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>

#include "test_support.h"
#include "vlight/lightfield/image.h"

namespace vlight::capture {
namespace {

double min_pair_distance(const CapturePlan& plan) {
  double best = std::numeric_limits<double>::infinity();
  for (size_t i = 0; i < plan.positions.size(); ++i)
    for (size_t j = i + 1; j < plan.positions.size(); ++j)
      best = std::min(best, glm::length(plan.positions[i] - plan.positions[j]));
  return best;
}

double max_abs_xy(const CapturePlan& plan) {
  double m = 0.0;
  for (const auto& p : plan.positions) m = std::max({m, std::abs(p.x), std::abs(p.y)});
  return m;
}

void write_text(const std::filesystem::path& file, const std::string& text) {
  std::ofstream(file) << text;
}

TEST(Plan, Naemura2002PresetHas128DistinctPositionsOnZ0) {
  auto plan = preset_plan("naemura2002");
  ASSERT_TRUE(plan.ok()) << plan.message();
  EXPECT_EQ(plan->positions.size(), 128u);
  EXPECT_EQ(plan->source, "naemura2002");
  EXPECT_GT(min_pair_distance(*plan), 0.04);  // nearest pair: 0.045 m apart
  for (const auto& p : plan->positions) EXPECT_EQ(p.z, 0.0);
  EXPECT_NEAR(max_abs_xy(*plan), 0.63, 1e-12);  // outer: 8 x 0.18 m covers 1.26 m
}

TEST(Plan, Naemura2002LevelsExtents) {
  auto outer = make_grid_plan({{8, 8, 0.18}});
  auto inner = make_grid_plan({{8, 8, 0.09}});
  ASSERT_TRUE(outer.ok() && inner.ok());
  EXPECT_NEAR(max_abs_xy(*outer), 0.63, 1e-12);
  EXPECT_NEAR(max_abs_xy(*inner), 0.315, 1e-12);
  EXPECT_EQ(outer->positions.size(), 64u);
  EXPECT_EQ(inner->positions.size(), 64u);
}

TEST(Plan, SerpentineOrder) {
  auto plan = preset_plan("naemura2002");
  ASSERT_TRUE(plan.ok());
  const auto& p = plan->positions;
  int direction_changes = 0, prev_dir = 0;
  for (size_t i = 1; i < p.size(); ++i) {
    ASSERT_GE(p[i].y, p[i - 1].y) << "rows by increasing y, at " << i;
    if (p[i].y == p[i - 1].y) {
      const int dir = p[i].x > p[i - 1].x ? 1 : -1;
      if (prev_dir != 0 && dir != prev_dir) ++direction_changes;
      prev_dir = dir;
    }
  }
  EXPECT_EQ(direction_changes, 15);  // 16 rows, alternating
  // The same positions in raster order (every row left to right) travel further.
  CapturePlan raster = *plan;
  std::sort(
      raster.positions.begin(), raster.positions.end(),
      [](const glm::dvec3& a, const glm::dvec3& b) { return a.y != b.y ? a.y < b.y : a.x < b.x; });
  EXPECT_LT(travel_length_m(*plan), travel_length_m(raster));
}

TEST(Plan, CoincidentPositionsKeptOnce) {
  auto same = make_grid_plan({{3, 3, 0.1}, {3, 3, 0.1}});
  ASSERT_TRUE(same.ok());
  EXPECT_EQ(same->positions.size(), 9u);
  auto nested = make_grid_plan({{3, 3, 0.2}, {5, 5, 0.1}}, 0.5);  // 3x3@0.2 lies inside 5x5@0.1
  ASSERT_TRUE(nested.ok());
  EXPECT_EQ(nested->positions.size(), 25u);
  for (const auto& p : nested->positions) EXPECT_EQ(p.z, 0.5);
  EXPECT_FALSE(make_grid_plan({}).ok());
}

TEST(Plan, TravelLength) {
  CapturePlan plan;
  plan.positions = {{0, 0, 0}, {3, 4, 0}, {3, 4, 1}};
  EXPECT_DOUBLE_EQ(travel_length_m(plan), 6.0);
  EXPECT_EQ(travel_length_m(CapturePlan{}), 0.0);
}

TEST(Plan, ParseLevels) {
  auto levels = parse_levels("8x8@0.18, 4x2@0.09");
  ASSERT_TRUE(levels.ok()) << levels.message();
  ASSERT_EQ(levels->size(), 2u);
  EXPECT_EQ((*levels)[0].nx, 8);
  EXPECT_EQ((*levels)[1].nx, 4);
  EXPECT_EQ((*levels)[1].ny, 2);
  EXPECT_DOUBLE_EQ((*levels)[1].pitch_m, 0.09);
}

TEST(Plan, ParseLevelsErrorsNameTheToken) {
  struct Case {
    const char* text;
    const char* token;
  };
  const Case cases[] = {
      {"8x8", "\"8x8\""},
      {"0x8@0.1", "\"0x8@0.1\""},
      {"1001x1@0.1", "1001x1@0.1"},
      {"8x8@0", "\"8x8@0\""},
      {"8x8@-1", "8x8@-1"},
      {"8x8@nan", "8x8@nan"},
      {"8x8@inf", "8x8@inf"},
      {"axb@0.1", "axb@0.1"},
      {"8x8@0.1,8x8@zz", "8x8@zz"},
      {"8x8@0.1,", "token 1"},
      {"8x8@0.1,,8x8@0.1", "token 1"},
  };
  for (const Case& c : cases) {
    auto r = parse_levels(c.text);
    ASSERT_FALSE(r.ok()) << c.text;
    EXPECT_NE(r.message().find(c.token), std::string::npos) << r.message();
    EXPECT_EQ(r.message().rfind("levels", 0), 0u) << r.message();
  }
  EXPECT_FALSE(parse_levels("").ok());
}

TEST(Plan, UnknownPresetListsKnownOnes) {
  auto r = preset_plan("nope");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("nope"), std::string::npos);
  EXPECT_NE(r.message().find("naemura2002"), std::string::npos);
}

TEST(Plan, JsonRoundTripIsExact) {
  test::TempDir dir;
  auto plan = preset_plan("naemura2002");
  ASSERT_TRUE(plan.ok());
  plan->positions[3] = {0.1 + 0.2, -1.0 / 3.0, 1e-17};  // awkward doubles
  const auto file = dir / "plan.json";
  Status st = write_plan(file, *plan);
  ASSERT_TRUE(st.ok()) << st.message();
  auto back = read_plan(file);
  ASSERT_TRUE(back.ok()) << back.message();
  ASSERT_EQ(back->positions.size(), plan->positions.size());
  for (size_t i = 0; i < plan->positions.size(); ++i)
    EXPECT_EQ(back->positions[i], plan->positions[i]);
  // Atomic write: no temporary sibling left behind; rewriting replaces the file.
  ASSERT_TRUE(write_plan(file, *plan).ok());
  int files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path()))
    files += e.is_regular_file();
  EXPECT_EQ(files, 1);
}

TEST(Plan, RejectsBadPlans) {
  test::TempDir dir;
  const std::string good_light = R"({"id": 0, "position": [0, 0, 0]})";
  struct Case {
    std::string json;
    std::string expect;
  };
  const Case cases[] = {
      {R"({"format": "other", "version": 1, "lights": [)" + good_light + "]}", "format"},
      {R"({"version": 1, "lights": [)" + good_light + "]}", "format"},
      {R"({"format": "vlight.plan", "version": 2, "lights": [)" + good_light + "]}",
       "version: 2 is newer"},
      {R"({"format": "vlight.plan", "version": "1", "lights": [)" + good_light + "]}", "version"},
      {R"({"format": "vlight.plan", "version": 1, "lights": []})", "lights: empty"},
      {R"({"format": "vlight.plan", "version": 1})", "lights"},
      {R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [0, "a", 0]}]})",
       "lights[0].position[1]: not a number"},  // the element, named by the one JSON reader
      {R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [0, null, 0]}]})",
       "lights[0].position"},
      {R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [0, NaN, 0]}]})",
       "lights[0].position[1]: not a finite number"},  // NaN tokens reported at their field
      {R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [0, 1e999, 0]}]})",
       "plan.json"},
      {R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [0, 0]}]})",
       "lights[0].position"},
      {R"({"format": "vlight.plan", "version": 1, "lights": [{"position": [0, 0, 0]}]})",
       "lights[0].id"},
      {R"({"format": "vlight.plan", "version": 1, "lights": [)" + good_light + "," + good_light +
           "]}",
       "lights[1].id: duplicate id 0"},
      {R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [0, 0, 0]},
          {"id": 1, "position": [0.1, 0, 0]}, {"id": 2, "position": [0, 0, 0]}]})",
       "lights[2].position: duplicates lights[0]"},
      {R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [1e20, 0, 0]}]})",
       "lights[0].position[0]: beyond the limit"},
      {"{not json", "not valid JSON"},
  };
  for (const Case& c : cases) {
    const auto file = dir / "plan.json";
    write_text(file, c.json);
    auto r = read_plan(file);
    ASSERT_FALSE(r.ok()) << c.json;
    EXPECT_NE(r.message().find(c.expect), std::string::npos) << r.message();
    EXPECT_NE(r.message().find("plan.json"), std::string::npos) << r.message();
  }
  EXPECT_FALSE(read_plan(dir / "missing.json").ok());
}

TEST(Plan, RejectsTooManyLights) {
  test::TempDir dir;
  std::string json = R"({"format": "vlight.plan", "version": 1, "lights": [)";
  for (int i = 0; i <= 100000; ++i) {
    if (i) json += ',';
    json += R"({"id":)";
    json += std::to_string(i);
    json += R"(,"position":[0,0,0]})";
  }
  json += "]}";
  write_text(dir / "plan.json", json);
  auto r = read_plan(dir / "plan.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("limit"), std::string::npos) << r.message();
}

TEST(Plan, WriteRejectsNonFiniteAndEmpty) {
  test::TempDir dir;
  CapturePlan plan;
  EXPECT_FALSE(write_plan(dir / "a.json", plan).ok());
  plan.positions = {{0, std::nan(""), 0}};
  auto st = write_plan(dir / "a.json", plan);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("lights[0].position"), std::string::npos) << st.message();
  EXPECT_FALSE(std::filesystem::exists(dir / "a.json"));
}

TEST(Plan, DrawPlanWritesAnRgbPng) {
  test::TempDir dir;
  auto plan = preset_plan("naemura2002");
  ASSERT_TRUE(plan.ok());
  const auto png = dir / "plan.png";
  Status st = draw_plan(png, *plan, 200);
  ASSERT_TRUE(st.ok()) << st.message();
  auto header = lightfield::read_image_header(png);
  ASSERT_TRUE(header.ok()) << header.message();
  EXPECT_EQ(header->width, 200);
  EXPECT_EQ(header->height, 200);
  EXPECT_EQ(header->channels, 3);
  EXPECT_FALSE(draw_plan(dir / "bad.png", *plan, 0).ok());
  EXPECT_FALSE(draw_plan(dir / "bad.png", CapturePlan{}, 200).ok());
  CapturePlan one;
  one.positions = {{0.1, 0.2, 0}};
  EXPECT_TRUE(draw_plan(dir / "one.png", one, 64).ok());
}

}  // namespace
}  // namespace vlight::capture
