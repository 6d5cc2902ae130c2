// Scene files: the embedded sample and the parser's validation of outside input.
#include "vlight/capture/scene.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_support.h"

namespace vlight::capture {
namespace {

using nlohmann::json;

// A small valid scene: shapes[0] plane, [1] box, [2] sphere.
json base_scene() {
  return json::parse(R"({
    "format": "vlight.scene", "version": 1,
    "camera": {"width": 64, "height": 48, "fov_y_deg": 30},
    "object_center": [0, 0, 2], "light_intensity": 10, "samples_per_pixel": 4,
    "materials": [{"name": "white", "albedo": 0.8},
                  {"name": "shiny", "albedo": [0.5, 0.2, 0.1], "specular": 0.5, "shininess": 60}],
    "shapes": [
      {"type": "plane", "material": "white", "center": [0, 0, 3], "normal": [0, 0, -1],
       "u_axis": [1, 0, 0], "size": [2, 2]},
      {"type": "box", "material": "white", "center": [0, 0.2, 2], "size": [0.1, 0.1, 0.1],
       "rotation_deg": [0, 45, 0]},
      {"type": "sphere", "material": "shiny", "center": [0.2, 0, 2], "radius": 0.1}
    ]})");
}

Expected<Scene> parse(const json& j) { return parse_scene(j.dump(), "scene.json"); }

TEST(Scene, ParsesTheBaseScene) {
  auto scene = parse(base_scene());
  ASSERT_TRUE(scene.ok()) << scene.message();
  EXPECT_EQ(scene->camera.width, 64);
  EXPECT_EQ(scene->camera.height, 48);
  EXPECT_NEAR(scene->camera.fy, 24.0 / std::tan(15.0 * M_PI / 180.0), 1e-9);
  EXPECT_EQ(scene->samples_per_pixel, 4);
  ASSERT_EQ(scene->materials.size(), 2u);
  EXPECT_EQ(scene->materials[0].albedo, glm::dvec3(0.8));
  EXPECT_EQ(scene->materials[1].specular, glm::dvec3(0.5));
  EXPECT_EQ(scene->materials[1].shininess, 60.0);
  ASSERT_EQ(scene->shapes.size(), 3u);
  EXPECT_EQ(scene->shapes[0].kind, Shape::Kind::kPlane);
  EXPECT_EQ(scene->shapes[0].size.x, 2.0);
  EXPECT_EQ(scene->shapes[1].kind, Shape::Kind::kBox);
  EXPECT_EQ(scene->shapes[1].rotation_deg.y, 45.0);
  EXPECT_EQ(scene->shapes[2].kind, Shape::Kind::kSphere);
  EXPECT_EQ(scene->shapes[2].material, 1);
  EXPECT_EQ(scene->shapes[2].radius, 0.1);
  EXPECT_EQ(scene->source, "scene.json");
}

// The world's ambient light (the geometry-based modes' A): optional, 0.05 when absent.
TEST(Scene, AmbientLevel) {
  EXPECT_EQ(parse(base_scene())->ambient_level, 0.05);
  json j = base_scene();
  j["ambient_level"] = 0.2;
  EXPECT_EQ(parse(j)->ambient_level, 0.2);
  j["ambient_level"] = -1;
  auto bad = parse(j);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("ambient_level"), std::string::npos) << bad.message();
}

TEST(Scene, SampleSceneIsEmbedded) {
  const Scene s = sample_scene();
  EXPECT_EQ(s.camera.width, 320);
  EXPECT_EQ(s.camera.height, 240);
  EXPECT_TRUE(s.source.empty());
  EXPECT_GE(s.shapes.size(), 5u);
  EXPECT_GE(s.materials.size(), 4u);
  EXPECT_NEAR(s.object_center.z, 1.8, 0.2);
  bool glossy = false, sphere = false;
  for (const auto& m : s.materials) glossy = glossy || m.specular.x >= 0.3;
  for (const auto& sh : s.shapes) sphere = sphere || sh.kind == Shape::Kind::kSphere;
  EXPECT_TRUE(glossy);
  EXPECT_TRUE(sphere);
  // The embedded copy is the file in samples/.
  auto from_file =
      load_scene(std::filesystem::path(VLIGHT_SOURCE_DIR) / "samples/sample_scene.json");
  ASSERT_TRUE(from_file.ok()) << from_file.message();
  EXPECT_EQ(from_file->shapes.size(), s.shapes.size());
  EXPECT_EQ(from_file->camera.fy, s.camera.fy);
}

TEST(Scene, SampleSceneResizedKeepsTheFieldOfView) {
  const Scene big = sample_scene();
  const Scene small = sample_scene(48, 36);
  EXPECT_EQ(small.camera.width, 48);
  EXPECT_EQ(small.camera.height, 36);
  EXPECT_NEAR(small.camera.fy / small.camera.height, big.camera.fy / big.camera.height, 1e-12);
  EXPECT_EQ(small.shapes.size(), big.shapes.size());
}

TEST(Scene, RigToCamera) {
  json j = base_scene();
  j["camera"]["rig_to_camera"] = {{0, -1, 0, 0.1}, {1, 0, 0, 0.2}, {0, 0, 1, 0.3}, {0, 0, 0, 1}};
  auto scene = parse(j);
  ASSERT_TRUE(scene.ok()) << scene.message();
  EXPECT_EQ(scene->camera.rig_to_camera[3][0], 0.1);  // glm: [column][row]
  EXPECT_EQ(scene->camera.rig_to_camera[1][0], -1.0);
  j["camera"]["rig_to_camera"] = {{2, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}, {0, 0, 0, 1}};
  auto bad = parse(j);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.message().find("camera.rig_to_camera"), std::string::npos) << bad.message();
}

TEST(Scene, ErrorsNameFileAndField) {
  struct Case {
    const char* pointer;  // JSON pointer to change ("" = whole document)
    json value;
    const char* expect;
  };
  const Case cases[] = {
      {"/shapes/2/radius", -1, "scene.json: shapes[2].radius: must be > 0"},
      {"/shapes/2/radius", 0, "scene.json: shapes[2].radius: must be > 0"},
      {"/shapes/2/radius", "big", "scene.json: shapes[2].radius: not a number"},
      {"/shapes/2/raduis", 1, "scene.json: shapes[2].raduis: unknown field"},
      {"/shapes/1/material", "gold", "scene.json: shapes[1].material: unknown material \"gold\""},
      {"/shapes/1/type", "cone", "scene.json: shapes[1].type: unknown type \"cone\""},
      {"/shapes/1/size", {0.1, 0.0, 0.1}, "scene.json: shapes[1].size: must be > 0"},
      {"/shapes/1/center", {0, 0}, "scene.json: shapes[1].center: must be an array of 3"},
      {"/shapes/1/center", {0, "x", 0}, "scene.json: shapes[1].center[1]: not a number"},
      {"/shapes/0/normal", {0, 0, 0}, "scene.json: shapes[0].normal: must not be zero"},
      {"/shapes/0/u_axis", {0, 0, 2}, "scene.json: shapes[0].u_axis"},
      {"/shapes/0/size", {1, -1}, "scene.json: shapes[0].size: must be > 0"},
      {"/shapes/3", {{"type", "mesh"}, {"material", "white"}}, "scene.json: shapes[3].file"},
      {"/shapes/3",
       {{"type", "mesh"}, {"material", "white"}, {"file", "a.obj"}, {"scale", 0}},
       "scene.json: shapes[3].scale: must be > 0"},
      {"/format", "vlight.dataset", "scene.json: format"},
      {"/version", 2, "scene.json: version: 2 is newer"},
      {"/version", 0, "scene.json: version"},
      {"/camera/width", 0, "scene.json: camera.width"},
      {"/camera/width", 70000, "scene.json: camera.width"},
      {"/camera/height", 1.5, "scene.json: camera.height: must be an integer"},
      {"/camera/fov_y_deg", 180, "scene.json: camera.fov_y_deg"},
      {"/camera/fov_y_deg", -3, "scene.json: camera.fov_y_deg"},
      {"/samples_per_pixel", 3, "scene.json: samples_per_pixel"},
      {"/samples_per_pixel", 0, "scene.json: samples_per_pixel"},
      {"/light_intensity", 0, "scene.json: light_intensity: must be > 0"},
      {"/object_center", {0, 0, "z"}, "scene.json: object_center[2]"},
      {"/materials/0/albedo", 1.5, "scene.json: materials[0].albedo"},
      {"/materials/1/specular", {0, -0.1, 0}, "scene.json: materials[1].specular"},
      {"/materials/1/shininess", 0, "scene.json: materials[1].shininess"},
      {"/materials/1/name", "white", "scene.json: materials[1].name: duplicate material"},
      {"/materials", json::array(), "scene.json: materials"},
      {"/shapes", json::array(), "scene.json: shapes"},
      {"/extra", 1, "scene.json: extra: unknown field"},
      {"", json::array(), "scene.json: not a JSON object"},
  };
  for (const Case& c : cases) {
    json j = base_scene();
    if (*c.pointer == '\0') {
      j = c.value;
    } else {
      j[json::json_pointer(c.pointer)] = c.value;
    }
    auto r = parse(j);
    ASSERT_FALSE(r.ok()) << c.pointer << " = " << c.value.dump();
    EXPECT_NE(r.message().find(c.expect), std::string::npos)
        << c.pointer << ": got \"" << r.message() << "\", want \"" << c.expect << "\"";
  }
}

TEST(Scene, RejectsBadJsonText) {
  auto r = parse_scene("{\"format\": ", "scene.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("scene.json: not valid JSON"), std::string::npos) << r.message();
  // An overflowing number is either a parse error or a non-finite value: never accepted.
  std::string text = base_scene().dump();
  text.replace(text.find("\"radius\":0.1"), 12, "\"radius\":1e999");
  auto inf = parse_scene(text, "scene.json");
  ASSERT_FALSE(inf.ok());
  EXPECT_NE(inf.message().find("scene.json"), std::string::npos);
}

TEST(Scene, LoadSceneResolvesMeshesBesideTheFile) {
  test::TempDir dir;
  json j = base_scene();
  j["shapes"].push_back({{"type", "mesh"}, {"material", "white"}, {"file", "tri.obj"}});
  std::ofstream(dir / "s.json") << j.dump();
  auto scene = load_scene(dir / "s.json");
  ASSERT_TRUE(scene.ok()) << scene.message();
  EXPECT_EQ(scene->shapes[3].file, dir / "tri.obj");
  EXPECT_EQ(scene->source, dir / "s.json");
  auto missing = load_scene(dir / "none.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.message().find("none.json"), std::string::npos);
}

}  // namespace
}  // namespace vlight::capture
