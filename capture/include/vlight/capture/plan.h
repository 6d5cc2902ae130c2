// Capture planning: where the point light stands for each photograph, in capture order.
// Plan JSON: {"format": "vlight.plan", "version": 1, "lights": [{"id": 0, "position": [x, y, z]},
// ...]} in capture order, metres, rig frame (lightfield/types.h).
#pragma once

#include <filesystem>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"

namespace vlight::capture {

// One regular level of a multi-level grid: nx x ny lights at `pitch_m`, centred on the plane's
// origin (positions at (i - (nx - 1) / 2) * pitch).
struct GridLevel {
  int nx = 0;
  int ny = 0;
  double pitch_m = 0.0;
};

struct CapturePlan {
  std::vector<glm::dvec3> positions;  // capture order
  std::string source;                 // preset name or description, for the manifest
};

// "8x8@0.18,8x8@0.09" -> levels. Errors name the bad token.
Expected<std::vector<GridLevel>> parse_levels(const std::string& text);
// Union of the levels on the plane Z = z_m (coincident positions kept once), in serpentine
// order: rows by increasing y, alternating x direction, which keeps travel short.
Expected<CapturePlan> make_grid_plan(const std::vector<GridLevel>& levels, double z_m = 0.0);
// Presets: "naemura2002" (8x8 at 0.18 m + 8x8 at 0.09 m, 128 positions, Z = 0).
Expected<CapturePlan> preset_plan(const std::string& name);
// Total straight-line travel of the light from first to last position, metres.
double travel_length_m(const CapturePlan& plan);

Expected<CapturePlan> read_plan(const std::filesystem::path& file);
Status write_plan(const std::filesystem::path& file, const CapturePlan& plan);
// Draws the plan (positions, capture path, first light marked) as a PNG of `size_px` square.
Status draw_plan(const std::filesystem::path& png, const CapturePlan& plan, int size_px = 800);

}  // namespace vlight::capture
