// Capture planning: where the light stands for each photograph, in capture order. A plan holds
// point-light positions (a planar package) or distant-light directions (a directional package,
// an RTI dome). Plan JSON: {"format": "vlight.plan", "version": 1, "lights": [{"id": 0,
// "position": [x, y, z]}, ...]} in capture order, metres, rig frame (lightfield/types.h); a
// directional plan has "direction": [x, y, z] (unit, object -> light) instead of "position" in
// every light. An optional "source" string names what made the plan (a preset such as
// "dome:10x18,30x12,50x10,70x8"); read_plan's source is it, else the file's name.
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

// Exactly one of `positions` and `directions` is non-empty (write_plan and synth_package refuse
// a plan with both).
struct CapturePlan {
  std::vector<glm::dvec3> positions;  // point lights: metres, rig frame, capture order
  // Distant lights: unit vectors from the object towards the light, rig frame, capture order.
  std::vector<glm::dvec3> directions;
  std::string source;  // preset name or description, for the manifest

  bool directional() const { return !directions.empty(); }
  size_t size() const { return directional() ? directions.size() : positions.size(); }
};

// "8x8@0.18,8x8@0.09" -> levels. Errors name the bad token.
Expected<std::vector<GridLevel>> parse_levels(const std::string& text);
// Union of the levels on the plane Z = z_m (coincident positions kept once), in serpentine
// order: rows by increasing y, alternating x direction, which keeps travel short.
Expected<CapturePlan> make_grid_plan(const std::vector<GridLevel>& levels, double z_m = 0.0);

// One ring of a light dome: `count` lights evenly spaced in azimuth at `elevation_deg` above the
// object's surface plane (which faces the camera: elevation 90 is the zenith, direction
// (0, 0, -1), towards the camera).
struct DomeRing {
  double elevation_deg = 0.0;  // (0, 90)
  int count = 0;               // 1..360
};
inline constexpr int kMaxDomeLights = 256;  // rings + zenith: the kernel method's limit
inline constexpr const char* kDefaultDomeSpec = "10x18,30x12,50x10,70x8";  // + zenith: 49

// The unit direction (rig frame, object -> light) at `elevation_deg` above the surface plane and
// `azimuth_deg` counter-clockwise from +x as the camera sees it (RTI's frame: azimuth 90 is
// image-up, rig -y).
glm::dvec3 dome_direction(double elevation_deg, double azimuth_deg);
// "10x18,30x12" (ELEVATIONxCOUNT, degrees) -> rings sorted by elevation. Errors name the bad
// token: elevations in (0, 90) and distinct, counts 1..360, at most kMaxDomeLights lights in
// all with the zenith.
Expected<std::vector<DomeRing>> parse_dome_rings(const std::string& text);
// The rings from the lowest up, each ring's azimuths offset by half its step from the ring
// below, then the zenith light. Source "dome:SPEC" (SPEC as parse_dome_rings reads it).
Expected<CapturePlan> make_dome_plan(const std::vector<DomeRing>& rings);
// Held-out query directions for a dome: one ring between each pair of adjacent rings (at their
// mid elevation, as many as the sparser ring has lights) and one between the top ring and the
// zenith (mid elevation, as many as the top ring), each query ring's azimuths turned to lie as
// far as possible from every light of make_dome_plan(rings). Lowest first.
Expected<std::vector<glm::dvec3>> dome_between_rings(const std::vector<DomeRing>& rings);

// Presets: "naemura2002" (8x8 at 0.18 m + 8x8 at 0.09 m, 128 positions, Z = 0); "dome" or
// "dome:SPEC" (make_dome_plan, default kDefaultDomeSpec); "dome-queries" or "dome-queries:SPEC"
// (the directions of dome_between_rings, as a directional plan to render ground truth from).
Expected<CapturePlan> preset_plan(const std::string& name);
// Total straight-line travel of the light from first to last position, metres; for a
// directional plan the great-circle path on a dome of radius 1 m.
double travel_length_m(const CapturePlan& plan);

Expected<CapturePlan> read_plan(const std::filesystem::path& file);
Status write_plan(const std::filesystem::path& file, const CapturePlan& plan);
// Draws the plan (lights, capture path, first light marked) as a PNG of `size_px` square: a
// planar plan as seen from the camera, a directional one as the dome seen from the camera (its
// x, y: the zenith in the middle, the horizon the circle).
Status draw_plan(const std::filesystem::path& png, const CapturePlan& plan, int size_px = 800);

}  // namespace vlight::capture
