#include "cli_common.h"

#include <cmath>
#include <cstdio>
#include <iostream>

namespace vlight::cli {

int fail(const std::string& message) {
  std::string line = message;
  for (char& c : line)
    if (c == '\n') c = ' ';
  std::fprintf(stderr, "vlight: error: %s\n", line.c_str());
  return kExitFailed;
}

int fail(const Error& error) { return fail(error.message); }

int usage(const std::string& message) {
  fail(message);
  return kExitUsage;
}

glm::dvec3 parse_vec3(const std::string& option, const std::string& text) {
  glm::dvec3 v(0.0);
  const char* p = text.c_str();
  for (int i = 0; i < 3; ++i) {
    char* end = nullptr;
    double x = std::strtod(p, &end);
    if (end == p || !std::isfinite(x))
      throw UsageError{option + ": expected X,Y,Z (three finite numbers), got '" + text + "'"};
    v[i] = x;
    p = end;
    if (i < 2) {
      if (*p != ',')
        throw UsageError{option + ": expected X,Y,Z (three finite numbers), got '" + text + "'"};
      ++p;
    }
  }
  if (*p != '\0')
    throw UsageError{option + ": expected X,Y,Z (three finite numbers), got '" + text + "'"};
  return v;
}

void print_json(const nlohmann::json& j) {
  // Invalid UTF-8 (a Latin-1 file name, say) is replaced, never thrown.
  std::cout << j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) << std::endl;
}

CLI::Validator finite_number() {
  return CLI::Validator(
      [](std::string& s) -> std::string {
        char* end = nullptr;
        double v = std::strtod(s.c_str(), &end);
        if (end == s.c_str() || *end != '\0' || !std::isfinite(v)) return "not a finite number: " + s;
        return "";
      },
      "FINITE");
}

nlohmann::json to_json(const glm::dvec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); }

}  // namespace vlight::cli
