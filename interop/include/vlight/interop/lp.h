// RTI light-position files (.lp): a first line with the count, then one line per photograph,
// `FILE lx ly lz`, the unit direction towards the light in RTI convention (x right, y up,
// z towards the camera). Read tolerantly, as real files require: trailing spaces, tabs, CRLF,
// non-unit vectors (normalised, with a warning), a count that disagrees with the rows, rows
// naming missing files: each reported with its line number.
#pragma once

#include <filesystem>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"

namespace vlight::interop {

inline constexpr int kMaxLpLights = 10000;
inline constexpr int64_t kMaxLpBytes = int64_t{16} << 20;

struct LpEntry {
  std::string file;      // as written in the .lp (relative to the .lp's folder, usually)
  glm::dvec3 direction;  // unit vector, RTI convention
  int line = 0;          // 1-based line number in the .lp
};

struct LpFile {
  std::vector<LpEntry> entries;
  std::vector<std::string>
      warnings;  // "dirs.lp:7: direction not of unit length (0.97), normalised"
};

// Errors (one line, with the line number): no rows, a count over kMaxLpLights, a zero or
// non-finite vector, a malformed row. `check_files_in`: when not empty, rows naming files that
// do not exist there are warnings (the caller decides whether to skip them).
Expected<LpFile> parse_lp(const std::string& text, const std::string& name,
                          const std::filesystem::path& check_files_in = {});
Expected<LpFile> read_lp(const std::filesystem::path& file, bool check_files = true);
// Writes count + rows with 15 significant digits (atomic).
Status write_lp(const std::filesystem::path& file, const std::vector<LpEntry>& entries);

// RTI convention (x right, y up, z towards the camera) <-> vlight's rig frame (x right, y down,
// z forward, away from the camera): a light direction flips y and z.
glm::dvec3 rti_to_rig(const glm::dvec3& rti);
glm::dvec3 rig_to_rti(const glm::dvec3& rig);

}  // namespace vlight::interop
