// Flashlight pose paths: CSV, one pose per row `px,py,pz,dx,dy,dz[,cone_deg]` (metres, rig
// frame). An optional header row, blank lines and lines starting with '#' are skipped.
#pragma once

#include <filesystem>
#include <optional>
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
Status write_pose_path(const std::filesystem::path& file, const std::vector<VirtualLight>& poses);

}  // namespace vlight::lightfield
