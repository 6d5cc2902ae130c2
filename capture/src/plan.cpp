// Capture planning: multi-level grids, presets, plan files and plan drawings.
#include "vlight/capture/plan.h"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>
#include <system_error>

#include "vlight/lightfield/detail/json_reader.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/limits.h"

namespace vlight::capture {
namespace {

using nlohmann::json;

constexpr int kMaxLevelCount = 1000;   // lights per axis of one level
constexpr double kCoincidentM = 1e-9;  // positions closer than this are one position
constexpr const char* kPlanFormat = "vlight.plan";
constexpr int kPlanVersion = 1;
constexpr int64_t kMaxPlanBytes = int64_t{64} << 20;
constexpr int kMinDrawSize = 16;
constexpr int kMaxDrawSize = 8192;
constexpr double kPi = 3.14159265358979323846;
constexpr int kMaxRingCount = 360;       // lights in one dome ring
constexpr double kUnitTolerance = 1e-6;  // | |direction| - 1 | allowed in plan files
constexpr int kQueryTurnSteps = 720;     // candidate azimuth offsets of a query ring, per step

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return {};
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

bool parse_int(const std::string& s, int* out) {
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, *out);
  return ec == std::errc() && p == end;
}

bool parse_double(const std::string& s, double* out) {
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  auto [p, ec] = std::from_chars(s.data(), end, *out);
  return ec == std::errc() && p == end;
}

bool finite(const glm::dvec3& p) {
  return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z);
}

// Shortest text that reads back as the same double (nlohmann's number formatting).
std::string number_text(double v) { return json(v).dump(); }

// Degrees as a preset writes them: "10" rather than "10.0".
std::string degrees_text(double v) {
  if (v == std::floor(v) && std::abs(v) < 1e9) return std::to_string(int64_t(v));
  return number_text(v);
}

bool unit(const glm::dvec3& d) {
  return finite(d) && std::abs(glm::length(d) - 1.0) <= kUnitTolerance;
}

std::string length_text(const glm::dvec3& d) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.9g", glm::length(d));
  return buf;
}

// Rings valid for a dome (parse_dome_rings' limits), in any order; errors name rings[i].
Status check_rings(const std::vector<DomeRing>& rings) {
  if (rings.empty()) return make_error("", "rings", "no rings");
  int64_t total = 1;  // the zenith
  for (size_t i = 0; i < rings.size(); ++i) {
    const std::string field = "rings[" + std::to_string(i) + "]";
    const DomeRing& r = rings[i];
    if (!(r.elevation_deg > 0.0 && r.elevation_deg < 90.0))
      return make_error("", field, "elevation must be in (0, 90) degrees");
    if (r.count < 1 || r.count > kMaxRingCount)
      return make_error("", field, "count must be in 1.." + std::to_string(kMaxRingCount));
    for (size_t j = 0; j < i; ++j)
      if (rings[j].elevation_deg == r.elevation_deg)
        return make_error("", field, "same elevation as rings[" + std::to_string(j) + "]");
    total += r.count;
  }
  if (total > kMaxDomeLights)
    return make_error("", "rings",
                      std::to_string(total) + " lights with the zenith, more than " +
                          std::to_string(kMaxDomeLights));
  return {};
}

std::vector<DomeRing> sorted_rings(std::vector<DomeRing> rings) {
  std::stable_sort(rings.begin(), rings.end(), [](const DomeRing& a, const DomeRing& b) {
    return a.elevation_deg < b.elevation_deg;
  });
  return rings;
}

std::string dome_spec(const std::vector<DomeRing>& rings) {
  std::string spec;
  for (const DomeRing& r : rings) {
    if (!spec.empty()) spec += ",";
    spec += degrees_text(r.elevation_deg) + "x" + std::to_string(r.count);
  }
  return spec;
}

}  // namespace

Expected<std::vector<GridLevel>> parse_levels(const std::string& text) {
  const std::string field = "levels";
  if (trim(text).empty())
    return make_error("", field, "empty (expected e.g. \"8x8@0.18,8x8@0.09\")");
  std::vector<GridLevel> levels;
  std::stringstream ss(text);
  std::string raw;
  int index = 0;
  while (std::getline(ss, raw, ',')) {
    const std::string token = trim(raw);
    const std::string where = "token " + std::to_string(index) + " \"" + token + "\"";
    const auto x = token.find_first_of("xX");
    const auto at = token.find('@');
    if (x == std::string::npos || at == std::string::npos || at < x) {
      return make_error("", field, where + ": expected NXxNY@PITCH, e.g. 8x8@0.18");
    }
    GridLevel level;
    if (!parse_int(token.substr(0, x), &level.nx) ||
        !parse_int(token.substr(x + 1, at - x - 1), &level.ny)) {
      return make_error("", field, where + ": counts must be integers (NXxNY@PITCH)");
    }
    if (level.nx < 1 || level.nx > kMaxLevelCount || level.ny < 1 || level.ny > kMaxLevelCount) {
      return make_error("", field,
                        where + ": counts must be in 1.." + std::to_string(kMaxLevelCount));
    }
    if (!parse_double(token.substr(at + 1), &level.pitch_m)) {
      return make_error("", field, where + ": pitch must be a number (metres)");
    }
    if (!std::isfinite(level.pitch_m) || level.pitch_m <= 0.0) {
      return make_error("", field, where + ": pitch must be > 0 and finite");
    }
    levels.push_back(level);
    ++index;
  }
  // getline drops a trailing empty token ("8x8@0.1,"): report it rather than ignore it.
  if (!text.empty() && trim(text).back() == ',') {
    return make_error("", field, "token " + std::to_string(index) + " \"\": empty");
  }
  return levels;
}

Expected<CapturePlan> make_grid_plan(const std::vector<GridLevel>& levels, double z_m) {
  if (levels.empty()) return make_error("", "levels", "no levels");
  if (!std::isfinite(z_m)) return make_error("", "z", "not a finite number");
  int64_t total = 0;
  for (size_t i = 0; i < levels.size(); ++i) {
    const GridLevel& l = levels[i];
    const std::string field = "levels[" + std::to_string(i) + "]";
    if (l.nx < 1 || l.nx > kMaxLevelCount || l.ny < 1 || l.ny > kMaxLevelCount) {
      return make_error("", field, "counts must be in 1.." + std::to_string(kMaxLevelCount));
    }
    if (!std::isfinite(l.pitch_m) || l.pitch_m <= 0.0) {
      return make_error("", field, "pitch must be > 0 and finite");
    }
    total += int64_t{l.nx} * l.ny;
  }
  if (total > 4 * int64_t{kMaxLights}) {
    return make_error("", "levels", "more than " + std::to_string(kMaxLights) + " lights");
  }

  std::vector<glm::dvec2> points;
  points.reserve(size_t(total));
  for (const GridLevel& l : levels) {
    for (int j = 0; j < l.ny; ++j) {
      for (int i = 0; i < l.nx; ++i) {
        points.push_back({(i - (l.nx - 1) / 2.0) * l.pitch_m, (j - (l.ny - 1) / 2.0) * l.pitch_m});
      }
    }
  }
  std::sort(points.begin(), points.end(), [](const glm::dvec2& a, const glm::dvec2& b) {
    return a.y != b.y ? a.y < b.y : a.x < b.x;
  });

  // Rows: runs of y within kCoincidentM of the row's first point. Each row is sorted by x and
  // deduplicated, then emitted left-to-right or right-to-left alternately (serpentine).
  CapturePlan plan;
  std::string desc;
  for (size_t i = 0; i < levels.size(); ++i) {
    if (i) desc += ",";
    desc += std::to_string(levels[i].nx) + "x" + std::to_string(levels[i].ny) + "@" +
            number_text(levels[i].pitch_m);
  }
  plan.source = "grid " + desc + (z_m != 0.0 ? " z=" + number_text(z_m) : "");
  bool forward = true;
  size_t begin = 0;
  while (begin < points.size()) {
    size_t end = begin + 1;
    while (end < points.size() && points[end].y - points[begin].y <= kCoincidentM) ++end;
    std::vector<glm::dvec2> row(points.begin() + long(begin), points.begin() + long(end));
    std::sort(row.begin(), row.end(),
              [](const glm::dvec2& a, const glm::dvec2& b) { return a.x < b.x; });
    std::vector<glm::dvec2> unique;
    for (const glm::dvec2& p : row) {
      if (unique.empty() || p.x - unique.back().x > kCoincidentM) unique.push_back(p);
    }
    if (!forward) std::reverse(unique.begin(), unique.end());
    for (const glm::dvec2& p : unique) plan.positions.push_back({p.x, p.y, z_m});
    forward = !forward;
    begin = end;
  }
  if (plan.positions.size() > size_t(kMaxLights)) {
    return make_error("", "levels", "more than " + std::to_string(kMaxLights) + " lights");
  }
  return plan;
}

glm::dvec3 dome_direction(double elevation_deg, double azimuth_deg) {
  if (elevation_deg == 90.0) return {0.0, 0.0, -1.0};  // exact zenith
  const double e = elevation_deg * kPi / 180.0, a = azimuth_deg * kPi / 180.0;
  // RTI (x right, y up, z towards the camera) -> rig (x right, y down, z away): (x, -y, -z).
  // (+ 0.0 turns -0 into 0, which plan files then write as 0.0.)
  return {std::cos(e) * std::cos(a) + 0.0, -std::cos(e) * std::sin(a) + 0.0, -std::sin(e) + 0.0};
}

Expected<std::vector<DomeRing>> parse_dome_rings(const std::string& text) {
  const std::string field = "dome";
  if (trim(text).empty())
    return make_error(
        "", field,
        std::string("empty (expected ELEVATIONxCOUNT,..., e.g. \"") + kDefaultDomeSpec + "\")");
  std::vector<DomeRing> rings;
  std::stringstream ss(text);
  std::string raw;
  int index = 0;
  int64_t total = 1;  // the zenith
  while (std::getline(ss, raw, ',')) {
    const std::string token = trim(raw);
    const std::string where = "token " + std::to_string(index) + " \"" + token + "\"";
    const auto x = token.find_first_of("xX");
    if (x == std::string::npos)
      return make_error("", field, where + ": expected ELEVATIONxCOUNT, e.g. 30x12");
    DomeRing ring;
    if (!parse_double(token.substr(0, x), &ring.elevation_deg))
      return make_error("", field, where + ": elevation must be a number (degrees)");
    if (!(ring.elevation_deg > 0.0 && ring.elevation_deg < 90.0))
      return make_error("", field,
                        where + ": elevation must be in (0, 90) degrees (the zenith is added)");
    if (!parse_int(token.substr(x + 1), &ring.count))
      return make_error("", field, where + ": count must be an integer");
    if (ring.count < 1 || ring.count > kMaxRingCount)
      return make_error("", field,
                        where + ": count must be in 1.." + std::to_string(kMaxRingCount));
    for (const DomeRing& r : rings)
      if (r.elevation_deg == ring.elevation_deg)
        return make_error("", field, where + ": a ring at this elevation is already given");
    total += ring.count;
    if (total > kMaxDomeLights)
      return make_error("", field,
                        where + ": more than " + std::to_string(kMaxDomeLights) +
                            " lights in all (with the zenith)");
    rings.push_back(ring);
    ++index;
  }
  if (trim(text).back() == ',')
    return make_error("", field, "token " + std::to_string(index) + " \"\": empty");
  return sorted_rings(std::move(rings));
}

Expected<CapturePlan> make_dome_plan(const std::vector<DomeRing>& input) {
  if (Status st = check_rings(input); !st) return st.error();
  const std::vector<DomeRing> rings = sorted_rings(input);
  CapturePlan plan;
  plan.source = "dome:" + dome_spec(rings);
  for (size_t k = 0; k < rings.size(); ++k) {
    const double step = 360.0 / rings[k].count;
    const double offset = (k % 2) * 0.5 * step;  // half a step from the ring below
    for (int j = 0; j < rings[k].count; ++j)
      plan.directions.push_back(dome_direction(rings[k].elevation_deg, offset + j * step));
  }
  plan.directions.push_back(dome_direction(90.0, 0.0));
  return plan;
}

Expected<std::vector<glm::dvec3>> dome_between_rings(const std::vector<DomeRing>& input) {
  auto plan = make_dome_plan(input);
  if (!plan) return plan.error();
  const std::vector<DomeRing> rings = sorted_rings(input);
  const std::vector<glm::dvec3>& lights = plan->directions;
  std::vector<glm::dvec3> queries;
  for (size_t k = 0; k < rings.size(); ++k) {
    const bool top = k + 1 == rings.size();
    const double elevation =
        0.5 * (rings[k].elevation_deg + (top ? 90.0 : rings[k + 1].elevation_deg));
    const int count = top ? rings[k].count : std::min(rings[k].count, rings[k + 1].count);
    const double step = 360.0 / count;
    // The turn of the query ring whose nearest light is farthest (largest angle: smallest dot).
    double best_turn = 0.0, best_dot = 2.0;
    for (int s = 0; s < kQueryTurnSteps; ++s) {
      const double turn = step * s / kQueryTurnSteps;
      double worst = -2.0;
      for (int j = 0; j < count && worst < best_dot; ++j) {
        const glm::dvec3 q = dome_direction(elevation, turn + j * step);
        for (const glm::dvec3& l : lights) worst = std::max(worst, glm::dot(q, l));
      }
      if (worst < best_dot) best_dot = worst, best_turn = turn;
    }
    for (int j = 0; j < count; ++j)
      queries.push_back(dome_direction(elevation, best_turn + j * step));
  }
  return queries;
}

Expected<CapturePlan> preset_plan(const std::string& name) {
  if (name == "naemura2002") {
    // Paper: outer 8x8 at 0.18 m (1.26 m wide) + inner 8x8 at 0.09 m (0.63 m), Z = 0.
    auto plan = make_grid_plan({{8, 8, 0.18}, {8, 8, 0.09}}, 0.0);
    if (plan) plan->source = "naemura2002";
    return plan;
  }
  // "dome", "dome:SPEC", "dome-queries", "dome-queries:SPEC".
  for (const std::string kind : {"dome", "dome-queries"}) {
    if (name != kind && name.rfind(kind + ":", 0) != 0) continue;
    const std::string spec = name == kind ? kDefaultDomeSpec : name.substr(kind.size() + 1);
    auto rings = parse_dome_rings(spec);
    if (!rings) return rings.error();
    if (kind == "dome") return make_dome_plan(*rings);
    auto queries = dome_between_rings(*rings);
    if (!queries) return queries.error();
    CapturePlan plan;
    plan.directions = std::move(*queries);
    plan.source = "dome-queries:" + dome_spec(*rings);
    return plan;
  }
  return make_error("", "preset",
                    "unknown preset \"" + name +
                        "\" (known: naemura2002, dome[:ELEVxCOUNT,...], dome-queries[:...])");
}

double travel_length_m(const CapturePlan& plan) {
  double length = 0.0;
  if (plan.directional()) {  // great circles on a 1 m dome
    for (size_t i = 1; i < plan.directions.size(); ++i) {
      const double c =
          glm::dot(glm::normalize(plan.directions[i]), glm::normalize(plan.directions[i - 1]));
      length += std::acos(std::clamp(c, -1.0, 1.0));
    }
    return length;
  }
  for (size_t i = 1; i < plan.positions.size(); ++i) {
    length += glm::length(plan.positions[i] - plan.positions[i - 1]);
  }
  return length;
}

namespace {

Expected<CapturePlan> read_plan_impl(const std::filesystem::path& file) {
  const std::string name = file.string();
  auto text = lightfield::read_text_file(file, kMaxPlanBytes);
  if (!text) return text.error();
  const lightfield::detail::JsonReader r(name);
  auto parsed = r.parse(*text);
  if (!parsed) return parsed.error();
  const json& doc = *parsed;
  if (Status st = r.format(doc, kPlanFormat, kPlanVersion); !st) return st.error();
  const json* lights_json = nullptr;
  if (Status st = r.array(doc, "lights", "", &lights_json); !st) return st.error();
  const json& lights = *lights_json;
  if (lights.empty()) return make_error(name, "lights", "empty (a plan needs at least one light)");
  if (lights.size() > size_t(kMaxLights)) {
    return make_error(name, "lights",
                      std::to_string(lights.size()) + " lights, more than the limit " +
                          std::to_string(kMaxLights));
  }
  CapturePlan plan;
  if (Status st = r.string(doc, "source", "", &plan.source, false); !st) return st.error();
  if (plan.source.empty()) plan.source = file.filename().string();
  std::vector<glm::dvec3> coords;  // positions or directions, as lights[0] has
  coords.reserve(lights.size());
  std::vector<int64_t> ids;
  ids.reserve(lights.size());
  bool directional = false;
  for (size_t i = 0; i < lights.size(); ++i) {
    const json& l = lights[i];
    const std::string field = "lights[" + std::to_string(i) + "]";
    if (!l.is_object()) return make_error(name, field, "must be an object");
    int64_t id = 0;
    if (Status st = r.integer(l, "id", field, &id, true, 0, kMaxLights - 1); !st) return st.error();
    ids.push_back(id);
    const bool has_direction = l.contains("direction"), has_position = l.contains("position");
    if (has_direction && has_position)
      return make_error(name, field, "has both \"position\" and \"direction\" (give one)");
    if (i == 0) {
      directional = has_direction;
    } else if (directional ? has_position : has_direction) {
      return make_error(name, field,
                        std::string("has \"") + (has_direction ? "direction" : "position") +
                            "\" but lights[0] has \"" + (directional ? "direction" : "position") +
                            "\" (a plan is all positions or all directions)");
    }
    glm::dvec3 p;
    if (directional) {
      if (Status st = r.vec3(l, "direction", field, &p, true); !st) return st.error();
      if (!unit(p))
        return make_error(name, field + ".direction",
                          "not a unit vector (length " + length_text(p) + ")");
    } else {
      if (Status st = r.vec3(l, "position", field, &p, true, false, kMaxCoordinateM); !st)
        return st.error();
    }
    coords.push_back(p);
  }
  std::vector<int64_t> sorted = ids;
  std::sort(sorted.begin(), sorted.end());
  const auto dup = std::adjacent_find(sorted.begin(), sorted.end());
  if (dup != sorted.end()) {
    const size_t at = size_t(std::find(ids.begin(), ids.end(), *dup) - ids.begin());
    const size_t again =
        size_t(std::find(ids.begin() + long(at) + 1, ids.end(), *dup) - ids.begin());
    return make_error(name, "lights[" + std::to_string(again) + "].id",
                      "duplicate id " + std::to_string(*dup));
  }
  // Two photographs under one light would make a package that cannot be read.
  {
    std::map<std::array<int64_t, 3>, size_t> seen;
    for (size_t i = 0; i < coords.size(); ++i) {
      std::array<int64_t, 3> key;
      for (int k = 0; k < 3; ++k) key[k] = std::llround(coords[i][k] * 1e7);
      auto [it, inserted] = seen.emplace(key, i);
      if (!inserted)
        return make_error(
            name, "lights[" + std::to_string(i) + "]." + (directional ? "direction" : "position"),
            "duplicates lights[" + std::to_string(it->second) + "]");
    }
  }
  (directional ? plan.directions : plan.positions) = std::move(coords);
  return plan;
}

Status draw_plan_impl(const std::filesystem::path& png, const CapturePlan& plan, int size_px);

}  // namespace

Expected<CapturePlan> read_plan(const std::filesystem::path& file) {
  try {
    return read_plan_impl(file);
  } catch (const std::exception& e) {  // defensive: nlohmann type errors, allocation
    return make_error(file.string(), "", std::string("cannot read: ") + e.what());
  }
}

Status write_plan(const std::filesystem::path& file, const CapturePlan& plan) {
  const std::string name = file.string();
  if (!plan.positions.empty() && !plan.directions.empty())
    return make_error(name, "lights", "the plan has both positions and directions");
  const bool directional = plan.directional();
  const std::vector<glm::dvec3>& coords = directional ? plan.directions : plan.positions;
  const char* key = directional ? "direction" : "position";
  if (coords.empty()) return make_error(name, "lights", "empty plan");
  if (coords.size() > size_t(kMaxLights)) {
    return make_error(name, "lights", "more than " + std::to_string(kMaxLights) + " lights");
  }
  std::string out;
  out += "{\"format\": \"" + std::string(kPlanFormat) +
         "\", \"version\": " + std::to_string(kPlanVersion) + ",\n";
  if (!plan.source.empty()) out += " \"source\": " + json(plan.source).dump() + ",\n";
  out += " \"lights\": [\n";
  for (size_t i = 0; i < coords.size(); ++i) {
    const glm::dvec3& p = coords[i];
    const std::string field = "lights[" + std::to_string(i) + "]." + key;
    if (!finite(p)) return make_error(name, field, "not a finite number");
    if (directional && !unit(p))
      return make_error(name, field, "not a unit vector (length " + length_text(p) + ")");
    out += "  {\"id\": " + std::to_string(i) + ", \"" + key + "\": [" + number_text(p.x) + ", " +
           number_text(p.y) + ", " + number_text(p.z) + "]}";
    out += i + 1 < coords.size() ? ",\n" : "\n";
  }
  out += " ]}\n";
  return lightfield::write_file_atomic(file, out);
}

Status draw_plan(const std::filesystem::path& png, const CapturePlan& plan, int size_px) {
  try {
    return draw_plan_impl(png, plan, size_px);
  } catch (const std::exception& e) {  // cv::Exception, allocation
    return make_error(png.string(), "", std::string("cannot draw the plan: ") + e.what());
  }
}

namespace {

Status draw_plan_impl(const std::filesystem::path& png, const CapturePlan& plan, int size_px) {
  const std::string name = png.string();
  if (size_px < kMinDrawSize || size_px > kMaxDrawSize) {
    return make_error(name, "size",
                      "must be in " + std::to_string(kMinDrawSize) + ".." +
                          std::to_string(kMaxDrawSize) + " pixels");
  }
  // Planar: the positions seen from the camera (rig +X right, +Y down as image axes).
  // Directional: the dome seen from the camera, each direction's x, y (the unit disc).
  const bool directional = plan.directional();
  const std::vector<glm::dvec3>& coords = directional ? plan.directions : plan.positions;
  if (coords.empty()) return make_error(name, "", "empty plan");
  glm::dvec2 lo(1e300), hi(-1e300);
  for (const glm::dvec3& p : coords) {
    if (!finite(p)) return make_error(name, "", "plan has a non-finite light");
    lo = glm::min(lo, glm::dvec2(p));
    hi = glm::max(hi, glm::dvec2(p));
  }
  if (directional) lo = glm::dvec2(-1.0), hi = glm::dvec2(1.0);
  // Equal scale on both axes.
  const glm::dvec2 mid = 0.5 * (lo + hi);
  double span = std::max(hi.x - lo.x, hi.y - lo.y);
  if (!(span > 1e-12)) span = 1.0;
  const double margin = 0.08 * size_px;
  const double scale = (size_px - 2.0 * margin) / span;
  auto to_px = [&](const glm::dvec3& p) {
    return cv::Point2d(size_px / 2.0 + (p.x - mid.x) * scale,
                       size_px / 2.0 + (p.y - mid.y) * scale);
  };
  constexpr int kShift = 4;  // sub-pixel bits for cv drawing
  auto fixed = [&](const cv::Point2d& p) {
    return cv::Point(int(std::lround(p.x * (1 << kShift))), int(std::lround(p.y * (1 << kShift))));
  };

  cv::Mat image(size_px, size_px, CV_8UC3, cv::Scalar(255, 255, 255));  // channels are R, G, B
  const int thick = std::max(1, size_px / 400);
  // Directional: the horizon and the 30 and 60 degree elevations as faint circles.
  if (directional) {
    for (const double elevation_deg : {0.0, 30.0, 60.0}) {
      const double r = std::cos(elevation_deg * kPi / 180.0) * scale;
      cv::circle(image, fixed(to_px(glm::dvec3(0.0))), int(std::lround(r * (1 << kShift))),
                 cv::Scalar(225, 225, 225), thick, cv::LINE_AA, kShift);
    }
  }
  // Rig origin (the camera; directional: the zenith) as a faint cross.
  const cv::Point2d o = to_px(glm::dvec3(0.0));
  const double arm = 0.02 * size_px;
  cv::line(image, fixed(o - cv::Point2d(arm, 0)), fixed(o + cv::Point2d(arm, 0)),
           cv::Scalar(225, 225, 225), thick, cv::LINE_AA, kShift);
  cv::line(image, fixed(o - cv::Point2d(0, arm)), fixed(o + cv::Point2d(0, arm)),
           cv::Scalar(225, 225, 225), thick, cv::LINE_AA, kShift);
  for (size_t i = 1; i < coords.size(); ++i) {
    cv::line(image, fixed(to_px(coords[i - 1])), fixed(to_px(coords[i])), cv::Scalar(200, 200, 200),
             thick, cv::LINE_AA, kShift);
  }
  // Points coloured by capture order, blue (first) to red (last).
  const double radius = std::max(2.0, 0.006 * size_px);
  const size_t n = coords.size();
  for (size_t i = 0; i < n; ++i) {
    const double t = n > 1 ? double(i) / double(n - 1) : 0.0;
    const cv::Scalar colour(255.0 * t, 60.0, 255.0 * (1.0 - t));
    cv::circle(image, fixed(to_px(coords[i])), int(radius * (1 << kShift)), colour, cv::FILLED,
               cv::LINE_AA, kShift);
  }
  // The first light: a black ring.
  cv::circle(image, fixed(to_px(coords[0])), int(2.2 * radius * (1 << kShift)), cv::Scalar(0, 0, 0),
             std::max(1, thick + 1), cv::LINE_AA, kShift);

  std::vector<uint8_t> data(image.data, image.data + size_t(size_px) * size_px * 3);
  return lightfield::write_png8(png, size_px, size_px, 3, data);
}

}  // namespace

}  // namespace vlight::capture
