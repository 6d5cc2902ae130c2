#include "vlight/lightfield/pose_path.h"

#include <cmath>
#include <sstream>

#include "vlight/lightfield/file_io.h"

namespace vlight::lightfield {

Status for_each_csv_row(const std::string& text,
                        const std::function<Status(int, const std::vector<std::string>&)>& row) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::vector<std::string> fields;
  while (std::getline(in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t start = line.find_first_not_of(" \t");
    if (start == std::string::npos || line[start] == '#') continue;
    fields.clear();
    std::stringstream ls(line);
    std::string f;
    while (std::getline(ls, f, ',')) fields.push_back(f);
    if (line.back() == ',') fields.push_back("");
    if (Status s = row(line_no, fields); !s) return s;
  }
  return {};
}

Expected<std::vector<VirtualLight>> parse_pose_path(const std::string& text,
                                                    const std::string& file,
                                                    std::optional<double> default_cone) {
  static const char* kNames[] = {"px", "py", "pz", "dx", "dy", "dz", "cone_deg"};
  std::vector<VirtualLight> poses;
  bool first_content = true;
  Status status =
      for_each_csv_row(text, [&](int line_no, const std::vector<std::string>& fields) -> Status {
        const std::string where = file + ":" + std::to_string(line_no);
        // A header: the first content line whose first field is not a number.
        if (first_content) {
          first_content = false;
          char* end = nullptr;
          std::strtod(fields[0].c_str(), &end);
          if (end == fields[0].c_str()) return {};
        }
        if (fields.size() < 6 || fields.size() > 7)
          return Error{where + ": expected 6 or 7 fields (px,py,pz,dx,dy,dz[,cone_deg]), got " +
                       std::to_string(fields.size())};
        double v[7];
        for (size_t i = 0; i < fields.size(); ++i) {
          const char* s = fields[i].c_str();
          char* end = nullptr;
          v[i] = std::strtod(s, &end);
          while (end && (*end == ' ' || *end == '\t')) ++end;
          if (end == s || *end != '\0' || !std::isfinite(v[i]))
            return Error{where + ": " + kNames[i] + ": not a finite number ('" + fields[i] + "')"};
        }
        VirtualLight l;
        l.position = {v[0], v[1], v[2]};
        l.direction = {v[3], v[4], v[5]};
        if (glm::length(l.direction) == 0.0)
          return Error{where + ": dx,dy,dz: zero-length direction"};
        if (fields.size() == 7) {
          if (!(v[6] > 0 && v[6] < 90))
            return Error{where + ": cone_deg: must be in (0, 90) degrees, got " + fields[6]};
          l.cone_half_angle_deg = v[6];
        } else {
          l.cone_half_angle_deg = default_cone;
        }
        poses.push_back(l);
        if (poses.size() > size_t(kMaxPathRows))
          return Error{file + ": more than " + std::to_string(kMaxPathRows) + " poses"};
        return {};
      });
  if (!status) return status.error();
  if (poses.empty()) return Error{file + ": no poses"};
  return poses;
}

Expected<std::vector<VirtualLight>> read_pose_path(const std::filesystem::path& file,
                                                   std::optional<double> default_cone) {
  auto text = read_text_file(file, kMaxPathBytes);
  if (!text) return text.error();
  return parse_pose_path(*text, file.string(), default_cone);
}

Status write_pose_path(const std::filesystem::path& file, const std::vector<VirtualLight>& poses) {
  std::string out = "px,py,pz,dx,dy,dz,cone_deg\n";
  char buf[256];
  for (const auto& p : poses) {
    std::snprintf(buf, sizeof(buf), "%.6f,%.6f,%.6f,%.6f,%.6f,%.6f", p.position.x, p.position.y,
                  p.position.z, p.direction.x, p.direction.y, p.direction.z);
    out += buf;
    if (p.cone_half_angle_deg) {
      std::snprintf(buf, sizeof(buf), ",%.6g", *p.cone_half_angle_deg);
      out += buf;
    }
    out += "\n";
  }
  return write_file_atomic(file, out);
}

}  // namespace vlight::lightfield
