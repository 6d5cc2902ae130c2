// Flashlight pose paths: CSV, one pose per row `px,py,pz,dx,dy,dz[,cone_deg]` (metres, rig
// frame). An optional header row, blank lines and lines starting with '#' are skipped.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

// Errors name the file, line and column: "path.csv:7: pz: not a finite number". A row
// without a cone gets `default_cone_deg` (none = omnidirectional).
Expected<std::vector<VirtualLight>> read_pose_path(const std::filesystem::path& file,
                                                   std::optional<double> default_cone_deg = {});
Expected<std::vector<VirtualLight>> parse_pose_path(const std::string& text,
                                                    const std::string& file_name,
                                                    std::optional<double> default_cone_deg = {});
// The content rows of CSV text, in order: each line's comma-separated fields (a trailing comma
// gives an empty last field) with its 1-based number; blank lines and '#' comments skipped, CR-LF
// tolerated. `row` returns an error to stop. Shared by the pose CSV readers.
Status for_each_csv_row(
    const std::string& text,
    const std::function<Status(int line, const std::vector<std::string>& fields)>& row);

Status write_pose_path(const std::filesystem::path& file, const std::vector<VirtualLight>& poses);

}  // namespace vlight::lightfield
