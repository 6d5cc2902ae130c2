#include "vlight/interop/lp.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "vlight/lightfield/file_io.h"

namespace vlight::interop {
namespace fs = std::filesystem;

glm::dvec3 rti_to_rig(const glm::dvec3& v) { return {v.x, -v.y, -v.z}; }
glm::dvec3 rig_to_rti(const glm::dvec3& v) { return {v.x, -v.y, -v.z}; }

namespace {

// Splits on spaces and tabs; a trailing '\r' (CRLF) is dropped.
std::vector<std::string> fields_of(std::string line) {
  if (!line.empty() && line.back() == '\r') line.pop_back();
  std::vector<std::string> out;
  size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    size_t j = i;
    while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
    if (j > i) out.push_back(line.substr(i, j - i));
    i = j;
  }
  return out;
}

bool to_double(const std::string& s, double* v) {
  char* end = nullptr;
  *v = std::strtod(s.c_str(), &end);
  return end != s.c_str() && *end == '\0' && std::isfinite(*v);
}

}  // namespace

namespace {
// A line of outside input for a message: quoted, control bytes as '?', at most 60 characters.
std::string quoted_excerpt(const std::string& line) {
  std::string out = "'";
  for (size_t i = 0; i < line.size() && i < 60; ++i)
    out += (static_cast<unsigned char>(line[i]) < 0x20 || line[i] == 0x7f) ? '?' : line[i];
  out += line.size() > 60 ? "'... (" + std::to_string(line.size()) + " bytes)" : "'";
  return out;
}
}  // namespace

Expected<LpFile> parse_lp(const std::string& text, const std::string& name,
                          const fs::path& check_files_in) {
  LpFile lp;
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  long declared = -1;
  int declared_line = 0;
  while (std::getline(in, line)) {
    ++line_no;
    auto f = fields_of(line);
    if (f.empty()) continue;
    const std::string where = name + ":" + std::to_string(line_no);
    if (declared < 0) {  // the count line
      char* end = nullptr;
      declared = std::strtol(f[0].c_str(), &end, 10);
      if (f.size() != 1 || *end != '\0' || declared < 0)
        return Error{where + ": expected the number of lights on the first line, got " +
                     quoted_excerpt(line)};
      if (declared > kMaxLpLights)
        return Error{where + ": " + std::to_string(declared) + " lights exceed the limit of " +
                     std::to_string(kMaxLpLights)};
      declared_line = line_no;
      continue;
    }
    if (f.size() != 4)
      return Error{where + ": expected 'FILE lx ly lz', got " + std::to_string(f.size()) +
                   " fields"};
    // RTIBuilder-style rows name Windows paths (C:\capture\image00.jpg): the file is taken
    // from the .lp's folder by its last component, as RTI tools do.
    if (const size_t slash = f[0].find_last_of('\\'); slash != std::string::npos) {
      const std::string base = f[0].substr(slash + 1);
      lp.warnings.push_back(where + ": Windows path '" + f[0].substr(0, 200) + "': using '" + base +
                            "'");
      f[0] = base;
    }
    glm::dvec3 d;
    for (int k = 0; k < 3; ++k)
      if (!to_double(f[1 + k], &d[k]))
        return Error{where + ": " + "xyz"[k] + std::string(": not a finite number ('") + f[1 + k] +
                     "')"};
    const double len = glm::length(d);
    if (!std::isfinite(len))  // 1e200: the squares overflow, d / len would be (0, 0, 0)
      return Error{where + ": light direction overflows when normalised (its length is beyond " +
                   "the range of a double)"};
    if (!(len > 1e-9)) return Error{where + ": zero-length light direction"};
    if (std::abs(len - 1.0) > 1e-3) {
      char buf[64];
      std::snprintf(buf, sizeof(buf), "%.4g", len);
      lp.warnings.push_back(where + ": direction not of unit length (" + buf + "), normalised");
    }
    if (!check_files_in.empty()) {
      std::error_code ec;
      if (!fs::exists(check_files_in / f[0], ec))
        lp.warnings.push_back(where + ": '" + f[0] + "' does not exist");
    }
    lp.entries.push_back({f[0], d / len, line_no});
    if (lp.entries.size() > size_t(kMaxLpLights))
      return Error{name + ": more than " + std::to_string(kMaxLpLights) + " rows"};
  }
  if (declared < 0 || lp.entries.empty()) return Error{name + ": no light rows"};
  if (size_t(declared) != lp.entries.size())
    lp.warnings.push_back(name + ":" + std::to_string(declared_line) + ": header says " +
                          std::to_string(declared) + " lights, the file has " +
                          std::to_string(lp.entries.size()) + " rows; using the rows");
  return lp;
}

Expected<LpFile> read_lp(const fs::path& file, bool check_files) {
  auto text = lightfield::read_text_file(file, kMaxLpBytes);
  if (!text) return text.error();
  const fs::path folder = file.parent_path().empty() ? fs::path(".") : file.parent_path();
  return parse_lp(*text, file.string(), check_files ? folder : fs::path());
}

Status write_lp(const fs::path& file, const std::vector<LpEntry>& entries) {
  if (entries.empty()) return make_error(file.string(), "", "no lights to write");
  std::string out = std::to_string(entries.size()) + "\n";
  char buf[128];
  for (const auto& e : entries) {
    if (e.file.empty() || e.file.find_first_of(" \t\r\n") != std::string::npos)
      return make_error(file.string(), e.file, "file names in .lp files cannot contain spaces");
    std::snprintf(buf, sizeof(buf), " %.15g %.15g %.15g\n", e.direction.x, e.direction.y,
                  e.direction.z);
    out += e.file + buf;
  }
  return lightfield::write_file_atomic(file, out);
}

}  // namespace vlight::interop
