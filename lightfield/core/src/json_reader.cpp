#include "vlight/lightfield/detail/json_reader.h"

#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>

#include "vlight/lightfield/limits.h"

namespace vlight::lightfield::detail {
namespace {

constexpr const char* kNonFinite = "\x01non-finite number";

// Replaces bare NaN / Infinity / -Infinity tokens outside strings by the marker string.
std::string replace_non_finite_tokens(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  bool in_string = false;
  for (size_t i = 0; i < text.size(); ++i) {
    char c = text[i];
    if (in_string) {
      out += c;
      if (c == '\\' && i + 1 < text.size())
        out += text[++i];
      else if (c == '"')
        in_string = false;
      continue;
    }
    if (c == '"') {
      in_string = true;
      out += c;
      continue;
    }
    for (const char* token : {"-Infinity", "Infinity", "NaN"}) {
      const size_t len = std::strlen(token);
      if (text.compare(i, len, token) == 0) {
        out += "\"\\u0001non-finite number\"";
        i += len - 1;
        c = 0;
        break;
      }
    }
    if (c) out += c;
  }
  return out;
}

// A value that stands for a number that is not finite: the NaN / Infinity marker, or a string
// spelling one ("nan", "inf", "-Infinity"): reported as "not a finite number", not "not a number".
bool is_marker(const nlohmann::json& v) {
  if (!v.is_string()) return false;
  const std::string& s = v.get_ref<const std::string&>();
  if (s == kNonFinite) return true;
  std::string t;
  for (char c : s) t += char(std::tolower(static_cast<unsigned char>(c)));
  if (!t.empty() && (t[0] == '-' || t[0] == '+')) t.erase(0, 1);
  return t == "nan" || t == "inf" || t == "infinity";
}

// A limit as text: whole numbers without decimals ("1000000"), others as %g.
std::string num(double x) {
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  char b[64];
  if (x == std::floor(x) && std::abs(x) < 1e15)
    std::snprintf(b, sizeof(b), "%.0f", x);
  else
    std::snprintf(b, sizeof(b), "%g", x);
  return b;
}
std::string range_text(double lo, double hi) {
  std::string r = "[";  // built piecewise: GCC 12 misreports "[" + string (-Wrestrict)
  r.append(num(lo)).append(", ").append(num(hi)).append("]");
  return r;
}

}  // namespace

Error JsonReader::error(const std::string& field, const std::string& what) const {
  return make_error(file_, field, what);
}

Status JsonReader::fail(const std::string& field, const std::string& what) const {
  if (problems_) problems_->push_back({field, what});
  return error(field, what);
}

Expected<nlohmann::json> JsonReader::parse(const std::string& text) const {
  bool too_deep = false;
  json doc;
  try {
    // Nesting is limited before anything recursive (destruction, dump) touches the document.
    json::parser_callback_t depth_limit = [&](int depth, json::parse_event_t, json&) {
      if (depth > kMaxJsonDepth) too_deep = true;
      return !too_deep;
    };
    doc = json::parse(replace_non_finite_tokens(text), depth_limit);
  } catch (const json::exception& e) {
    std::string what = e.what();
    const auto pos = what.find("] ");
    return fail("", "not valid JSON: " + (pos != std::string::npos ? what.substr(pos + 2) : what))
        .error();
  }
  if (too_deep)
    return fail("", "nested deeper than " + std::to_string(kMaxJsonDepth) + " levels").error();
  if (!doc.is_object()) return fail("", "not a JSON object").error();
  return doc;
}

Status JsonReader::format(const json& doc, const char* format, int64_t max_version,
                          int64_t* version) const {
  const json* f = member(doc, "format");
  if (!f || !f->is_string() || *f != format)
    return fail("format", std::string("must be \"") + format + "\"");
  int64_t v = 0;
  if (Status s = integer(doc, "version", "", &v); !s) return s;
  if (v > max_version)
    return fail("version", std::to_string(v) + " is newer than this build reads (" +
                               std::to_string(max_version) + ")");
  if (v < 1) return fail("version", "must be >= 1");
  if (version) *version = v;
  return {};
}

const nlohmann::json* JsonReader::member(const json& obj, const char* key) const {
  if (!obj.is_object()) return nullptr;
  auto it = obj.find(key);
  return it == obj.end() || it->is_null() ? nullptr : &*it;
}

Status JsonReader::keys(const json& obj, const std::string& field,
                        std::initializer_list<const char*> allowed) const {
  for (auto it = obj.begin(); it != obj.end(); ++it) {
    bool known = it.key() == "comment";
    for (const char* a : allowed) known = known || it.key() == a;
    if (!known) return fail(join(field, it.key()), "unknown field");
  }
  return {};
}

Status JsonReader::object(const json& parent, const char* key, const std::string& field,
                          const json** out, bool required) const {
  const json* v = member(parent, key);
  if (!v) return required ? fail(join(field, key), "missing") : Status{};
  if (!v->is_object()) return fail(join(field, key), "must be an object");
  *out = v;
  return {};
}

Status JsonReader::array(const json& parent, const char* key, const std::string& field,
                         const json** out, bool required) const {
  const json* v = member(parent, key);
  if (!v) return required ? fail(join(field, key), "missing") : Status{};
  if (!v->is_array()) return fail(join(field, key), "must be an array");
  *out = v;
  return {};
}

Status JsonReader::finite(const json& v, const std::string& field, double* out,
                          double limit) const {
  if (is_marker(v)) return fail(field, "not a finite number");
  if (!v.is_number()) return fail(field, "not a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) return fail(field, "not a finite number");
  if (std::abs(d) > limit) return fail(field, "beyond the limit of +-" + num(limit));
  *out = d;
  return {};
}

Status JsonReader::number(const json& obj, const char* key, const std::string& field, double* out,
                          bool required, double lo, double hi) const {
  const json* v = member(obj, key);
  const std::string f = join(field, key);
  if (!v) return required ? fail(f, "missing") : Status{};
  double d = 0;
  if (Status s = finite(*v, f, &d); !s) return s;
  if (d < lo || d > hi) return fail(f, "must be in " + range_text(lo, hi));
  *out = d;
  return {};
}

Status JsonReader::integer(const json& obj, const char* key, const std::string& field, int64_t* out,
                           bool required, int64_t lo, int64_t hi) const {
  const json* v = member(obj, key);
  const std::string f = join(field, key);
  if (!v) return required ? fail(f, "missing") : Status{};
  if (!v->is_number_integer()) return fail(f, "must be an integer");
  const bool in_range = v->is_number_unsigned()
                            ? (hi >= 0 && v->get<uint64_t>() <= uint64_t(hi) &&
                               (lo <= 0 || v->get<uint64_t>() >= uint64_t(lo)))
                            : (v->get<int64_t>() >= lo && v->get<int64_t>() <= hi);
  if (!in_range) return fail(f, "must be in " + std::to_string(lo) + ".." + std::to_string(hi));
  *out = v->get<int64_t>();
  return {};
}

bool JsonReader::is_non_finite_token(const json& v) {
  return v.is_string() && v.get_ref<const std::string&>() == kNonFinite;
}

Status JsonReader::string(const json& obj, const char* key, const std::string& field,
                          std::string* out, bool required) const {
  const json* v = member(obj, key);
  const std::string f = join(field, key);
  if (!v) return required ? fail(f, "missing") : Status{};
  if (!v->is_string() || v->get_ref<const std::string&>() == kNonFinite)
    return fail(f, "not a string");
  *out = v->get<std::string>();
  return {};
}

Status JsonReader::numbers(const json& obj, const char* key, const std::string& field, int n,
                           double* out, bool required, bool scalar_ok, double limit) const {
  const json* v = member(obj, key);
  const std::string f = join(field, key);
  if (!v) return required ? fail(f, "missing") : Status{};
  if (scalar_ok && (v->is_number() || is_marker(*v))) {
    double d = 0;
    if (Status s = finite(*v, f, &d, limit); !s) return s;
    for (int i = 0; i < n; ++i) out[i] = d;
    return {};
  }
  if (!v->is_array() || v->size() != size_t(n))
    return fail(f, "must be an array of " + std::to_string(n) + " numbers" +
                       (scalar_ok ? " or one number" : ""));
  double tmp[16];
  for (int i = 0; i < n && i < 16; ++i)
    if (Status s = finite((*v)[size_t(i)], f + "[" + std::to_string(i) + "]", &tmp[i], limit); !s)
      return s;
  for (int i = 0; i < n && i < 16; ++i) out[i] = tmp[i];
  return {};
}

Status JsonReader::vec3(const json& obj, const char* key, const std::string& field, glm::dvec3* out,
                        bool required, bool scalar_ok, double limit) const {
  double v[3] = {(*out)[0], (*out)[1], (*out)[2]};
  if (Status s = numbers(obj, key, field, 3, v, required, scalar_ok, limit); !s) return s;
  *out = glm::dvec3(v[0], v[1], v[2]);
  return {};
}

}  // namespace vlight::lightfield::detail
