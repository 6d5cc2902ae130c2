// The one JSON reader (lightfield/detail/json_reader.h) behind every input file: the same
// fault gives the same one-line message, naming the file and the field, in the package
// manifest, the scene, the capture plan and the modes' projector / camera files.
#include <gtest/gtest.h>

#include <fstream>

#include "test_support.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/lightfield/package.h"
#include "vlight/modes/modes.h"

namespace vlight::test {
namespace {

// The manifest reports every problem at once: the one at `field`, as "FILE: FIELD: what".
std::string manifest_message(const std::string& text, const std::string& field) {
  for (const auto& p : lightfield::parse_manifest(text, "m.json", nullptr))
    if (p.field == field) return p.file + ": " + p.field + ": " + p.what;
  return "";
}

TEST(JsonReaders, SameFaultSameMessage) {
  // A NaN token where a finite number belongs.
  EXPECT_EQ(
      modes::parse_projector(R"({"width": 64, "height": 48, "fov_y_deg": NaN, "position": [0, 0, 0],
                                       "direction": [0, 0, 1]})",
                             "p.json")
          .message(),
      "p.json: fov_y_deg: not a finite number");
  EXPECT_EQ(modes::parse_intrinsics(R"({"width": 64, "height": NaN, "fov_y_deg": 40})", "c.json")
                .message(),
            "c.json: height: not a finite number");
  const std::string scene = R"({"format": "vlight.scene", "version": 1,
      "camera": {"width": 32, "height": 24, "fov_y_deg": Infinity}, "shapes": []})";
  EXPECT_EQ(capture::parse_scene(scene, "s.json").message(),
            "s.json: camera.fov_y_deg: not a finite number");
  const TempDir dir;
  const auto plan = dir.path() / "plan.json";
  std::ofstream(plan)
      << R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [0, -Infinity, 0]}]})";
  EXPECT_EQ(capture::read_plan(plan).message(),
            plan.string() + ": lights[0].position[1]: not a finite number");
  const std::string manifest =
      R"({"format": "vlight.dataset", "version": 1, "camera": {"width": NaN}})";
  EXPECT_EQ(manifest_message(manifest, "camera.width"), "m.json: camera.width: must be an integer");
  const std::string manifest2 =
      R"({"format": "vlight.dataset", "version": 1, "camera": {"fx": NaN}})";
  EXPECT_EQ(manifest_message(manifest2, "camera.fx"), "m.json: camera.fx: not a finite number");

  // A string where a number belongs; a missing field; a non-integer where an integer belongs.
  EXPECT_EQ(modes::parse_intrinsics(R"({"width": "wide", "height": 48, "fov_y_deg": 40})", "c.json")
                .message(),
            "c.json: width: not a number");
  EXPECT_EQ(modes::parse_intrinsics(R"({"height": 48, "fov_y_deg": 40})", "c.json").message(),
            "c.json: width: missing");
  std::ofstream(plan)
      << R"({"format": "vlight.plan", "version": 1, "lights": [{"id": 0.5, "position": [0, 0, 0]}]})";
  EXPECT_EQ(capture::read_plan(plan).message(),
            plan.string() + ": lights[0].id: must be an integer");
  EXPECT_EQ(
      capture::parse_scene(R"({"format": "vlight.scene", "version": 1.5})", "s.json").message(),
      "s.json: version: must be an integer");
  // A NaN token where a string belongs: refused at its field, not read as a name or a file.
  const std::string named = R"({"format": "vlight.scene", "version": 1,
      "camera": {"width": 32, "height": 24, "fov_y_deg": 40},
      "materials": [{"name": NaN, "albedo": [0.5, 0.5, 0.5]}], "shapes": []})";
  EXPECT_EQ(capture::parse_scene(named, "s.json").message(),
            "s.json: materials[0].name: not a string");
  const std::string mesh = R"({"format": "vlight.scene", "version": 1,
      "camera": {"width": 32, "height": 24, "fov_y_deg": 40},
      "materials": [{"name": "grey", "albedo": [0.5, 0.5, 0.5]}],
      "shapes": [{"type": "mesh", "material": "grey", "file": Infinity}]})";
  EXPECT_EQ(capture::parse_scene(mesh, "s.json").message(), "s.json: shapes[0].file: not a string");
  // Nesting beyond the limit, in any of them.
  const std::string deep = std::string(100, '[') + std::string(100, ']');
  EXPECT_EQ(modes::parse_intrinsics("{\"a\": " + deep + "}", "c.json").message(),
            "c.json: nested deeper than 64 levels");
  EXPECT_EQ(capture::parse_scene("{\"a\": " + deep + "}", "s.json").message(),
            "s.json: nested deeper than 64 levels");
}

}  // namespace
}  // namespace vlight::test
