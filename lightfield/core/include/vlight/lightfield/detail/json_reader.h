// The one JSON reader of every input file (package manifest, scene, capture plan, the modes'
// camera and projector files): parsing with the limits (nesting, NaN / Infinity tokens reported
// at their field) and typed field access, every error one line "FILE: FIELD: what" in one
// wording. A detail of the project's own modules (it names nlohmann::json), not of its API.
#pragma once

#include <cstdint>
#include <glm/glm.hpp>
#include <initializer_list>
#include <limits>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"

namespace vlight::lightfield::detail {

// A field's problem, for readers that report every problem at once (the manifest's check).
struct JsonProblem {
  std::string field, what;
};

class JsonReader {
 public:
  using json = nlohmann::json;
  static constexpr double kInf = std::numeric_limits<double>::infinity();

  // `file` names the source in every message. With `problems`, each error is also recorded
  // there (and the caller may go on reading other fields).
  explicit JsonReader(std::string file, std::vector<JsonProblem>* problems = nullptr)
      : file_(std::move(file)), problems_(problems) {}

  // Parses a document nested at most kMaxJsonDepth deep; bare NaN / Infinity tokens (as
  // Python's json writes them) become a marker that number() reports as "not a finite number".
  // The root must be an object.
  Expected<json> parse(const std::string& text) const;
  // {"format": FORMAT, "version": 1..max_version} at the root.
  Status format(const json& doc, const char* format, int64_t max_version,
                int64_t* version = nullptr) const;

  Error error(const std::string& field, const std::string& what) const;

  // Absent and null fields are "missing" when required, else left as they are (Status ok).
  // Rejects keys outside `allowed` ("comment" is always allowed).
  Status keys(const json& obj, const std::string& field,
              std::initializer_list<const char*> allowed) const;
  Status object(const json& parent, const char* key, const std::string& field, const json** out,
                bool required = true) const;
  Status array(const json& parent, const char* key, const std::string& field, const json** out,
               bool required = true) const;
  Status number(const json& obj, const char* key, const std::string& field, double* out,
                bool required = true, double lo = -kInf, double hi = kInf) const;
  Status integer(const json& obj, const char* key, const std::string& field, int64_t* out,
                 bool required = true, int64_t lo = INT64_MIN, int64_t hi = INT64_MAX) const;
  Status string(const json& obj, const char* key, const std::string& field, std::string* out,
                bool required = true) const;
  // `n` (at most 16) finite numbers within +-limit; with `scalar_ok` one number fills them all.
  Status numbers(const json& obj, const char* key, const std::string& field, int n, double* out,
                 bool required = true, bool scalar_ok = false, double limit = kInf) const;
  Status vec3(const json& obj, const char* key, const std::string& field, glm::dvec3* out,
              bool required = true, bool scalar_ok = false, double limit = kInf) const;
  // One value that must be a finite number (an element of a larger structure).
  Status finite(const json& v, const std::string& field, double* out, double limit = kInf) const;

  static std::string join(const std::string& field, const std::string& key) {
    return field.empty() ? key : field + "." + key;
  }
  const std::string& file() const { return file_; }
  // A bare NaN / Infinity token of the parsed document (for free-form values read as they are).
  static bool is_non_finite_token(const json& v);

 private:
  Status fail(const std::string& field, const std::string& what) const;
  const json* member(const json& obj, const char* key) const;
  std::string file_;
  std::vector<JsonProblem>* problems_;
};

}  // namespace vlight::lightfield::detail
