#include "vlight/lightfield/package.h"

#include <fcntl.h>  // AT_FDCWD, renameat2
#include <openssl/evp.h>
#include <stdio.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <unordered_map>

#include "vlight/lightfield/detail/json_reader.h"
#include "vlight/lightfield/exr_file.h"
#include "vlight/lightfield/file_io.h"

namespace vlight::lightfield {
namespace fs = std::filesystem;
using nlohmann::json;

std::string Problem::to_string() const {
  std::string s = file;
  if (!field.empty()) s += (s.empty() ? "" : ": ") + field;
  return s + (s.empty() ? "" : ": ") + what;
}

// ---------------------------------------------------------------------------------------------
// SHA-256

// Whether any of n half floats is an infinity or NaN (exponent all ones), 8 at a time with SSE2.
bool any_non_finite(const uint16_t* p, size_t n) {
  size_t i = 0;
  bool bad = false;
#if defined(__SSE2__)
  const __m128i exponent = _mm_set1_epi16(0x7c00);
  __m128i acc = _mm_setzero_si128();
  for (; i + 8 <= n; i += 8) {
    const __m128i v =
        _mm_and_si128(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + i)), exponent);
    acc = _mm_or_si128(acc, _mm_cmpeq_epi16(v, exponent));
  }
  bad = _mm_movemask_epi8(acc) != 0;
#endif
  for (; i < n; ++i) bad |= (p[i] & 0x7c00) == 0x7c00;
  return bad;
}

std::string sha256_hex(const unsigned char* md, unsigned len) {
  static const char* kHex = "0123456789abcdef";
  std::string hex;
  for (unsigned i = 0; i < len; ++i) {
    hex += kHex[md[i] >> 4];
    hex += kHex[md[i] & 15];
  }
  return hex;
}

std::string sha256_bytes(const void* data, size_t size) {
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_Digest(data, size, md, &len, EVP_sha256(), nullptr);
  return sha256_hex(md, len);
}

// The whole of a file expected to hold `bytes`, into *data (its memory reused): empty (with
// *size its size) when it holds another number, so that a wrong file is never read whole.
Status read_exactly_into(const fs::path& file, uint64_t bytes, uint64_t* size,
                         std::vector<char>* data) {
  std::FILE* f = std::fopen(file.c_str(), "rb");
  if (!f) return make_error(file.string(), "", "cannot be opened");
  std::error_code ec;
  *size = fs::file_size(file, ec);
  if (ec) {
    std::fclose(f);
    return make_error(file.string(), "", "cannot be read: " + ec.message());
  }
  if (*size == bytes) {
    data->resize(bytes);  // its memory reused: only growth beyond the last file is zeroed
    const bool ok = std::fread(data->data(), 1, bytes, f) == bytes;
    std::fclose(f);
    if (!ok) return make_error(file.string(), "", "read error");
    return {};
  }
  std::fclose(f);
  data->clear();
  return {};
}

Expected<std::vector<char>> read_exactly(const fs::path& file, uint64_t bytes, uint64_t* size) {
  std::vector<char> data;
  if (Status s = read_exactly_into(file, bytes, size, &data); !s) return s.error();
  return data;
}

Expected<std::string> sha256_file(const fs::path& file) {
  std::FILE* f = std::fopen(file.c_str(), "rb");
  if (!f) return make_error(file.string(), "", "cannot be opened");
  EVP_MD_CTX* ctx = EVP_MD_CTX_new();
  EVP_DigestInit_ex(ctx, EVP_sha256(), nullptr);
  std::vector<unsigned char> buf(1 << 20);
  size_t n;
  while ((n = std::fread(buf.data(), 1, buf.size(), f)) > 0) EVP_DigestUpdate(ctx, buf.data(), n);
  bool read_error = std::ferror(f) != 0;
  std::fclose(f);
  unsigned char md[EVP_MAX_MD_SIZE];
  unsigned int len = 0;
  EVP_DigestFinal_ex(ctx, md, &len);
  EVP_MD_CTX_free(ctx);
  if (read_error) return make_error(file.string(), "", "read error");
  return sha256_hex(md, len);
}

// ---------------------------------------------------------------------------------------------
// Manifest parsing

namespace {

// Light coordinates (positions for planar, directions for directional packages): finite, within
// kMaxCoordinateM, and no two equal (to 0.1 micrometre, or 1e-7 for directions). Lights with
// checked[i] false (already reported) are skipped.
void check_light_coordinates(const Manifest& m, const std::vector<bool>& checked,
                             const std::string& file, std::vector<Problem>* out) {
  const bool planar = m.domain.kind == DomainKind::kPlanar;
  const char* name = planar ? ".position" : ".direction";
  std::map<std::array<int64_t, 3>, size_t> seen;
  for (size_t i = 0; i < m.lights.size(); ++i) {
    if (!checked[i]) continue;
    const glm::dvec3 c = planar ? m.lights[i].position : m.lights[i].direction;
    const std::string field = "lights[" + std::to_string(i) + "]" + name;
    bool ok = true;
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(c[k]) || std::abs(c[k]) > kMaxCoordinateM) ok = false;
    if (!ok) {
      out->push_back({file, field, "not finite or beyond the limit of +-1e6"});
      continue;
    }
    std::array<int64_t, 3> key;
    for (int k = 0; k < 3; ++k) key[k] = std::llround(c[k] * 1e7);
    auto [it, inserted] = seen.emplace(key, i);
    if (!inserted)
      out->push_back({file, field, "duplicates lights[" + std::to_string(it->second) + "]"});
  }
}

class ManifestParser {
 public:
  ManifestParser(std::string file, std::vector<Problem>* problems)
      : file_(std::move(file)), problems_(problems), reader_(file_, &found_) {}

  void problem(const std::string& field, const std::string& what) {
    problems_->push_back({file_, field, what});
  }

  // The reader's problems into ours; true when the field was read (present and valid).
  bool take(const Status& s, const json& obj, const char* key) {
    for (const auto& p : found_) problem(p.field, p.what);
    found_.clear();
    if (!s) return false;
    auto it = obj.find(key);
    return it != obj.end() && !it->is_null();
  }
  static std::string parent(const std::string& field, const char* key) {
    const size_t n = std::strlen(key);
    if (field.size() <= n) return "";
    return field.substr(0, field.size() - n - 1);
  }

  const json* member(const json& obj, const char* key, const std::string& field, bool required) {
    auto it = obj.find(key);
    if (it == obj.end() || it->is_null()) {
      if (required) problem(field, "missing");
      return nullptr;
    }
    return &*it;
  }

  // Typed fields through the one JSON reader (detail/json_reader.h), its problems collected.
  // `field` is the full name, the parent's followed by ".key".
  bool number(const json& obj, const char* key, const std::string& field, double* out,
              bool required = true) {
    return take(reader_.number(obj, key, parent(field, key), out, required), obj, key);
  }
  bool integer(const json& obj, const char* key, const std::string& field, int64_t* out,
               bool required = true) {
    return take(reader_.integer(obj, key, parent(field, key), out, required), obj, key);
  }
  bool string(const json& obj, const char* key, const std::string& field, std::string* out,
              bool required = true) {
    return take(reader_.string(obj, key, parent(field, key), out, required), obj, key);
  }
  bool vec3(const json& obj, const char* key, const std::string& field, glm::dvec3* out,
            bool required = true) {
    return take(reader_.vec3(obj, key, parent(field, key), out, required, false, kMaxCoordinateM),
                obj, key);
  }

  bool relative_file(const std::string& name, const std::string& field) {
    fs::path p(name);
    if (name.empty() || p.is_absolute()) {
      problem(field, "must be a relative path inside the package");
      return false;
    }
    for (const auto& part : p)
      if (part == "..") {
        problem(field, "must not leave the package ('..')");
        return false;
      }
    return true;
  }

  bool file_entry(const json& obj, const std::string& prefix, FileEntry* e) {
    bool ok = string(obj, "file", prefix + ".file", &e->file);
    ok = ok && relative_file(e->file, prefix + ".file");
    int64_t bytes = 0;
    if (integer(obj, "bytes", prefix + ".bytes", &bytes)) {
      if (bytes < 0) problem(prefix + ".bytes", "negative");
      e->bytes = uint64_t(std::max<int64_t>(bytes, 0));
    } else {
      ok = false;
    }
    if (string(obj, "sha256", prefix + ".sha256", &e->sha256)) {
      bool hex = e->sha256.size() == 64 &&
                 std::all_of(e->sha256.begin(), e->sha256.end(),
                             [](char c) { return std::isxdigit(static_cast<unsigned char>(c)); });
      if (!hex) problem(prefix + ".sha256", "not 64 hexadecimal digits");
      std::transform(e->sha256.begin(), e->sha256.end(), e->sha256.begin(), ::tolower);
    } else {
      ok = false;
    }
    return ok;
  }

  // "flow": {"scale", "width", "height", "created", "edges": [{"a", "b", "file", "bytes",
  // "sha256"}]}: after the camera and the lights (its size and its light indices are checked).
  void parse_flow(const json& f, Manifest* m) {
    if (!f.is_object()) return problem("flow", "not an object");
    FlowFields flow;
    int64_t scale = 0, w = 0, h = 0;
    if (integer(f, "scale", "flow.scale", &scale)) {
      if (scale < 1 || scale > kMaxFlowScale)
        return problem("flow.scale", "must be in 1.." + std::to_string(kMaxFlowScale));
      flow.scale = int(scale);
      const int ew = flow_field_size(m->camera.width, flow.scale),
                eh = flow_field_size(m->camera.height, flow.scale);
      if (integer(f, "width", "flow.width", &w) && w != ew)
        problem("flow.width", std::to_string(w) + ", the camera's width at scale " +
                                  std::to_string(scale) + " is " + std::to_string(ew));
      if (integer(f, "height", "flow.height", &h) && h != eh)
        problem("flow.height", std::to_string(h) + ", the camera's height at scale " +
                                   std::to_string(scale) + " is " + std::to_string(eh));
      flow.width = ew, flow.height = eh;
    }
    string(f, "created", "flow.created", &flow.created, false);
    const json* edges = member(f, "edges", "flow.edges", true);
    if (!edges) return;
    const size_t lights = m->lights.size();
    if (!edges->is_array()) return problem("flow.edges", "not an array");
    if (edges->size() > lights * size_t(kMaxFlowEdgesPerLight))
      return problem("flow.edges", std::to_string(edges->size()) + " edges exceed " +
                                       std::to_string(kMaxFlowEdgesPerLight) + " per light");
    std::set<std::pair<int, int>> seen;
    for (size_t i = 0; i < edges->size(); ++i) {
      const std::string field = "flow.edges[" + std::to_string(i) + "]";
      const json& e = (*edges)[i];
      if (!e.is_object()) {
        problem(field, "not an object");
        continue;
      }
      FlowEdge edge;
      int64_t a = -1, b = -1;
      const bool has_a = integer(e, "a", field + ".a", &a);  // both read: both reported
      const bool has_b = integer(e, "b", field + ".b", &b);
      bool ok = has_a && has_b;
      for (auto [v, k] : {std::pair{a, ".a"}, {b, ".b"}})
        if (ok && (v < 0 || size_t(v) >= lights)) {
          problem(field + k, "light " + std::to_string(v) + " is not one of the " +
                                 std::to_string(lights) + " lights");
          ok = false;
        }
      if (ok && a == b) {
        problem(field + ".b", "the same light as a");
        ok = false;
      }
      if (ok && !seen.insert({std::min(a, b), std::max(a, b)}).second) {
        problem(field,
                "a second field for lights " + std::to_string(a) + " and " + std::to_string(b));
        ok = false;
      }
      edge.a = int(a), edge.b = int(b);
      if (file_entry(e, field, &edge.entry) && ok) flow.edges.push_back(edge);
    }
    m->flow = std::move(flow);
  }

  void parse(const json& j, Manifest* m) {
    if (!j.is_object()) {
      problem("", "not a JSON object");
      return;
    }
    std::string format;
    if (string(j, "format", "format", &format) && format != kDatasetFormat)
      problem("format", "is '" + format + "', expected '" + kDatasetFormat + "'");
    int64_t version = 0;
    if (integer(j, "version", "version", &version)) {
      if (version > kDatasetVersion) {
        problem("version", "version " + std::to_string(version) +
                               " is newer than this vlight reads (" +
                               std::to_string(kDatasetVersion) + "); upgrade vlight");
        return;  // the rest may mean something else
      }
      if (version < 1) problem("version", "must be >= 1");
      m->version = int(version);
    }
    string(j, "units", "units", &m->units, false);
    if (m->units != "m") problem("units", "is '" + m->units + "', only 'm' is supported");
    string(j, "frame", "frame", &m->frame, false);

    // domain
    if (const json* d = member(j, "domain", "domain", true)) {
      std::string type;
      if (string(*d, "type", "domain.type", &type)) {
        if (type == "planar")
          m->domain.kind = DomainKind::kPlanar;
        else if (type == "directional")
          m->domain.kind = DomainKind::kDirectional;
        else
          problem("domain.type", "is '" + type + "', expected 'planar' or 'directional'");
      }
      vec3(*d, "origin", "domain.origin", &m->domain.origin, false);
      vec3(*d, "normal", "domain.normal", &m->domain.normal, false);
      vec3(*d, "u_axis", "domain.u_axis", &m->domain.u_axis, false);
      vec3(*d, "v_axis", "domain.v_axis", &m->domain.v_axis, false);
      // Default object centre: 1.8 m in front of the light plane (the paper's rig) for planar
      // packages, the origin (the dome's centre) for directional ones.
      if (m->domain.kind == DomainKind::kDirectional) m->domain.object_center = glm::dvec3(0.0);
      vec3(*d, "object_center", "domain.object_center", &m->domain.object_center, false);
      for (auto [v, name] :
           {std::pair{&m->domain.normal, "normal"}, std::pair{&m->domain.u_axis, "u_axis"},
            std::pair{&m->domain.v_axis, "v_axis"}}) {
        double len = glm::length(*v);
        if (!(len > 1e-12))
          problem(std::string("domain.") + name, "zero-length vector");
        else
          *v /= len;
      }
    }

    // camera
    if (const json* c = member(j, "camera", "camera", true)) {
      int64_t w = 0, h = 0;
      const bool have_w = integer(*c, "width", "camera.width", &w);  // both report
      const bool have_h = integer(*c, "height", "camera.height", &h);
      const bool size_ok = have_w && have_h;
      if (size_ok) {
        if (w <= 0 || h <= 0 || w > kMaxImageDimension || h > kMaxImageDimension ||
            w * h > kMaxImagePixels) {
          problem("camera.width", std::to_string(w) + "x" + std::to_string(h) +
                                      " is outside the limits (1.." +
                                      std::to_string(kMaxImageDimension) + " per side, " +
                                      std::to_string(kMaxImagePixels) + " pixels)");
        } else {
          m->camera.width = int(w);
          m->camera.height = int(h);
        }
      }
      if (number(*c, "fx", "camera.fx", &m->camera.fx) && m->camera.fx <= 0)
        problem("camera.fx", "must be > 0");
      if (number(*c, "fy", "camera.fy", &m->camera.fy) && m->camera.fy <= 0)
        problem("camera.fy", "must be > 0");
      number(*c, "cx", "camera.cx", &m->camera.cx);
      number(*c, "cy", "camera.cy", &m->camera.cy);
      if (const json* r = member(*c, "rig_to_camera", "camera.rig_to_camera", false)) {
        if (!r->is_array() || r->size() != 16) {
          problem("camera.rig_to_camera", "not an array of 16 numbers (row-major 4x4)");
        } else {
          for (int i = 0; i < 16; ++i) {
            const json& e = (*r)[i];
            if (!e.is_number() || !std::isfinite(e.get<double>())) {
              problem("camera.rig_to_camera[" + std::to_string(i) + "]", "not a finite number");
              break;
            }
            m->camera.rig_to_camera[i % 4][i / 4] = e.get<double>();  // glm is column-major
          }
        }
      }
    }

    // color
    if (const json* c = member(j, "color", "color", false)) {
      string(*c, "space", "color.space", &m->color_space, false);
      string(*c, "encoding", "color.encoding", &m->color_encoding, false);
    }

    // The optional ambient view and depth map.
    for (auto [key, entry] : {std::pair{"ambient", &m->ambient}, std::pair{"depth", &m->depth}}) {
      if (const json* a = member(j, key, key, false)) {
        if (!a->is_object()) {
          problem(key, "not an object");
        } else {
          FileEntry e;
          if (file_entry(*a, key, &e)) *entry = e;
        }
      }
    }

    // lights
    const json* lights = member(j, "lights", "lights", true);
    if (lights) {
      if (!lights->is_array()) {
        problem("lights", "not an array");
      } else if (lights->empty()) {
        problem("lights", "no lights: a package needs at least one");
      } else if (lights->size() > size_t(kMaxLights)) {
        problem("lights", std::to_string(lights->size()) + " lights exceed the limit of " +
                              std::to_string(kMaxLights));
      } else {
        parse_lights(*lights, m);
      }
    }

    if (const json* c = member(j, "capture", "capture", false)) {
      if (c->is_object()) {
        string(*c, "plan", "capture.plan", &m->capture_plan, false);
        string(*c, "device", "capture.device", &m->capture_device, false);
        string(*c, "created", "capture.created", &m->capture_created, false);
      }
    }
    if (const json* f = member(j, "flow", "flow", false)) parse_flow(*f, m);
    if (const json* r = member(j, "recommendation", "recommendation", false)) {
      if (!r->is_object()) {
        problem("recommendation", "not an object");
      } else {
        Recommendation rec;
        if (string(*r, "method", "recommendation.method", &rec.method, true) && rec.method.empty())
          problem("recommendation.method", "empty");
        string(*r, "reason", "recommendation.reason", &rec.reason, false);
        string(*r, "created", "recommendation.created", &rec.created, false);
        string(*r, "protocol", "recommendation.protocol", &rec.protocol, false);
        if (const json* k = member(*r, "parameters", "recommendation.parameters", false)) {
          if (number(*k, "kernel_width", "recommendation.parameters.kernel_width",
                     &rec.kernel_width, false) &&
              rec.kernel_width < 0)
            problem("recommendation.parameters.kernel_width", "must be >= 0");
          if (number(*k, "kernel_lambda", "recommendation.parameters.kernel_lambda",
                     &rec.kernel_lambda, false) &&
              rec.kernel_lambda < 0)
            problem("recommendation.parameters.kernel_lambda", "must be >= 0");
          string(*k, "model", "recommendation.parameters.model", &rec.model, false);
        }
        if (const json* f = member(*r, "figures", "recommendation.figures", false)) {
          number(*f, "psnr_srgb8_db", "recommendation.figures.psnr_srgb8_db", &rec.psnr_srgb8_db,
                 false);
          number(*f, "psnr_linear_db", "recommendation.figures.psnr_linear_db", &rec.psnr_linear_db,
                 false);
          number(*f, "ms_per_frame", "recommendation.figures.ms_per_frame", &rec.ms_per_frame,
                 false);
          number(*f, "budget_ms", "recommendation.figures.budget_ms", &rec.budget_ms, false);
          double q = 0;
          if (number(*f, "queries", "recommendation.figures.queries", &q, false)) {
            if (q >= 0 && q <= 1e9 && q == std::floor(q))
              rec.queries = int(q);
            else
              problem("recommendation.figures.queries", "must be an integer in 0..1e9");
          }
        }
        m->recommendation = rec;
      }
    }
    if (const json* p = member(j, "provenance", "provenance", false)) {
      if (p->is_object()) {
        for (auto it = p->begin(); it != p->end(); ++it)
          m->provenance[it.key()] = detail::JsonReader::is_non_finite_token(*it)
                                        ? std::string("(not a finite number)")
                                    : it->is_string()    ? it->get<std::string>()
                                    : it->is_primitive() ? it->dump()
                                                         : std::string("(structured value)");
      }
    }
  }

  void parse_lights(const json& lights, Manifest* m) {
    const bool planar = m->domain.kind == DomainKind::kPlanar;
    m->lights.resize(lights.size());
    std::unordered_map<std::string, size_t> files;
    std::vector<bool> have_coord(lights.size(), false);
    for (size_t i = 0; i < lights.size(); ++i) {
      const std::string prefix = "lights[" + std::to_string(i) + "]";
      const json& l = lights[i];
      LightSample& s = m->lights[i];
      if (!l.is_object()) {
        problem(prefix, "not an object");
        continue;
      }
      int64_t id = int64_t(i);
      integer(l, "id", prefix + ".id", &id, false);
      s.id = int(id);
      FileEntry e;
      if (file_entry(l, prefix, &e)) {
        s.file = e.file;
        s.bytes = e.bytes;
        s.sha256 = e.sha256;
        auto [it, inserted] = files.emplace(s.file, i);
        if (!inserted)
          problem(prefix + ".file",
                  "'" + s.file + "' is also lights[" + std::to_string(it->second) + "].file");
      }
      bool have = false;
      if (planar) {
        have = vec3(l, "position", prefix + ".position", &s.position);
      } else {
        have = vec3(l, "direction", prefix + ".direction", &s.direction);
        if (have) {
          double len = glm::length(s.direction);
          if (!(len > 1e-12)) {
            problem(prefix + ".direction", "zero-length vector");
            have = false;
          } else {
            s.direction /= len;
          }
        }
      }
      have_coord[i] = have;
      if (vec3(l, "intensity", prefix + ".intensity", &s.intensity, false) &&
          (s.intensity.x < 0 || s.intensity.y < 0 || s.intensity.z < 0))
        problem(prefix + ".intensity", "must not be negative");
      if (number(l, "exposure", prefix + ".exposure", &s.exposure, false) && !(s.exposure > 0))
        problem(prefix + ".exposure", "must be > 0");
    }
    check_light_coordinates(*m, have_coord, file_, problems_);
  }

 private:
  std::string file_;
  std::vector<Problem>* problems_;
  std::vector<detail::JsonProblem> found_;
  detail::JsonReader reader_;
};

json vec_json(const glm::dvec3& v) { return json::array({v.x, v.y, v.z}); }

}  // namespace

std::vector<Problem> parse_manifest(const std::string& text, const std::string& file,
                                    Manifest* manifest) {
  std::vector<Problem> problems;
  std::vector<detail::JsonProblem> found;
  auto parsed = detail::JsonReader(file, &found).parse(text);
  if (!parsed) {
    for (const auto& p : found) problems.push_back({file, p.field, p.what});
    return problems;
  }
  const json& j = *parsed;
  Manifest m;
  ManifestParser(file, &problems).parse(j, &m);
  if (problems.empty() && manifest) *manifest = std::move(m);
  return problems;
}

std::string manifest_to_json(const Manifest& m) {
  json j;
  j["format"] = kDatasetFormat;
  j["version"] = m.version;
  j["units"] = m.units;
  j["frame"] = m.frame;
  json d;
  d["type"] = to_string(m.domain.kind);
  d["origin"] = vec_json(m.domain.origin);
  d["normal"] = vec_json(m.domain.normal);
  d["u_axis"] = vec_json(m.domain.u_axis);
  d["v_axis"] = vec_json(m.domain.v_axis);
  d["object_center"] = vec_json(m.domain.object_center);
  j["domain"] = d;
  json c;
  c["width"] = m.camera.width;
  c["height"] = m.camera.height;
  c["fx"] = m.camera.fx;
  c["fy"] = m.camera.fy;
  c["cx"] = m.camera.cx;
  c["cy"] = m.camera.cy;
  json r = json::array();
  for (int i = 0; i < 16; ++i) r.push_back(m.camera.rig_to_camera[i % 4][i / 4]);
  c["rig_to_camera"] = r;
  j["camera"] = c;
  j["color"] = {{"space", m.color_space}, {"encoding", m.color_encoding}};
  if (m.depth)
    j["depth"] = {{"file", m.depth->file}, {"bytes", m.depth->bytes}, {"sha256", m.depth->sha256}};
  if (m.ambient)
    j["ambient"] = {
        {"file", m.ambient->file}, {"bytes", m.ambient->bytes}, {"sha256", m.ambient->sha256}};
  else
    j["ambient"] = nullptr;
  json lights = json::array();
  for (const auto& s : m.lights) {
    json l;
    l["id"] = s.id;
    l["file"] = s.file;
    if (m.domain.kind == DomainKind::kPlanar)
      l["position"] = vec_json(s.position);
    else
      l["direction"] = vec_json(s.direction);
    l["intensity"] = vec_json(s.intensity);
    if (s.exposure != 1.0) l["exposure"] = s.exposure;
    l["bytes"] = s.bytes;
    l["sha256"] = s.sha256;
    lights.push_back(l);
  }
  j["lights"] = lights;
  j["capture"] = {
      {"plan", m.capture_plan}, {"device", m.capture_device}, {"created", m.capture_created}};
  json p = json::object();
  for (const auto& [k, v] : m.provenance) p[k] = v;
  j["provenance"] = p;
  if (const auto& f = m.flow) {
    json edges = json::array();
    for (const FlowEdge& e : f->edges)
      edges.push_back({{"a", e.a},
                       {"b", e.b},
                       {"file", e.entry.file},
                       {"bytes", e.entry.bytes},
                       {"sha256", e.entry.sha256}});
    j["flow"] = {{"scale", f->scale},
                 {"width", f->width},
                 {"height", f->height},
                 {"created", f->created},
                 {"edges", edges}};
  }
  if (const auto& r = m.recommendation) {
    json parameters = {{"kernel_width", r->kernel_width}, {"kernel_lambda", r->kernel_lambda}};
    if (!r->model.empty()) parameters["model"] = r->model;
    j["recommendation"] = {{"method", r->method},
                           {"parameters", parameters},
                           {"figures",
                            {{"psnr_srgb8_db", r->psnr_srgb8_db},
                             {"psnr_linear_db", r->psnr_linear_db},
                             {"ms_per_frame", r->ms_per_frame},
                             {"budget_ms", r->budget_ms},
                             {"queries", r->queries}}},
                           {"protocol", r->protocol},
                           {"reason", r->reason},
                           {"created", r->created}};
  }
  return j.dump(2) + "\n";
}

Status save_recommendation(const fs::path& package, const Recommendation& recommendation) {
  auto lock = DestinationLock::acquire(package);  // no writer replaces the package meanwhile
  if (!lock) return lock.error();
  const fs::path file = package / "manifest.json";
  auto text = read_text_file(file, kMaxManifestBytes);
  if (!text) return text.error();
  Manifest m;
  const auto problems = parse_manifest(*text, file.string(), &m);
  if (!problems.empty()) return Error{problems.front().to_string()};
  m.recommendation = recommendation;
  return write_file_atomic(file, manifest_to_json(m));
}

Status save_flow_fields(const fs::path& package, int scale,
                        const std::vector<std::pair<int, int>>& edges,
                        const std::function<Expected<Image>(size_t edge)>& field) {
  auto lock = DestinationLock::acquire(package);  // no writer replaces the package meanwhile
  if (!lock) return lock.error();
  const fs::path file = package / "manifest.json";
  auto text = read_text_file(file, kMaxManifestBytes);
  if (!text) return text.error();
  Manifest m;
  const auto problems = parse_manifest(*text, file.string(), &m);
  if (!problems.empty()) return Error{problems.front().to_string()};
  if (scale < 1 || scale > kMaxFlowScale)
    return Error{package.string() + ": flow scale " + std::to_string(scale) + " is not in 1.." +
                 std::to_string(kMaxFlowScale)};
  const int n = int(m.lights.size());
  if (edges.size() > size_t(n) * kMaxFlowEdgesPerLight)
    return Error{package.string() + ": " + std::to_string(edges.size()) + " flow fields exceed " +
                 std::to_string(kMaxFlowEdgesPerLight) + " per light"};
  std::set<std::pair<int, int>> seen;
  for (auto [a, b] : edges)
    if (a < 0 || b < 0 || a >= n || b >= n || a == b ||
        !seen.insert({std::min(a, b), std::max(a, b)}).second)
      return Error{package.string() + ": flow field for lights " + std::to_string(a) + " and " +
                   std::to_string(b) + ": not two distinct lights of the package, or repeated"};
  // A run killed before (its .partial, or a folder written but never named): removed.
  {
    std::error_code it_ec;
    const std::string named =
        m.flow && !m.flow->edges.empty()
            ? fs::path(m.flow->edges.front().entry.file).parent_path().string()
            : std::string();
    std::vector<fs::path> stale;
    for (const auto& entry : fs::directory_iterator(package, it_ec)) {
      const std::string n = entry.path().filename().string();
      std::string stem = n.size() > 8 && n.compare(n.size() - 8, 8, ".partial") == 0
                             ? n.substr(0, n.size() - 8)
                             : n;
      const bool ours = stem.size() > 5 && stem.rfind("flow-", 0) == 0 &&
                        std::all_of(stem.begin() + 5, stem.end(),
                                    [](char c) { return std::isxdigit(uint8_t(c)); });
      std::error_code st_ec;
      if (ours && n != named && fs::is_directory(fs::symlink_status(entry.path(), st_ec)))
        stale.push_back(entry.path());
    }
    for (const fs::path& p : stale) fs::remove_all(p, it_ec);
  }
  FlowFields flow;
  flow.scale = scale;
  flow.width = flow_field_size(m.camera.width, scale);
  flow.height = flow_field_size(m.camera.height, scale);
  const auto now = std::chrono::system_clock::now();
  {
    const std::time_t t = std::chrono::system_clock::to_time_t(now);
    std::tm tm{};
    gmtime_r(&t, &tm);
    char buf[32];
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
    flow.created = buf;
  }
  // A new folder named for the moment: the manifest names it only once every field is in it.
  char stamp[32];
  std::snprintf(stamp, sizeof stamp, "flow-%llx",
                static_cast<unsigned long long>(now.time_since_epoch().count()));
  const std::string name = stamp;
  const fs::path dir = package / name, tmp = package / (name + ".partial");
  std::error_code ec;
  fs::create_directories(tmp, ec);
  if (ec) return make_error(tmp.string(), "", "cannot create: " + ec.message());
  flow.edges.resize(edges.size());
  std::vector<std::string> errors(edges.size());
  tbb::parallel_for(size_t(0), edges.size(), [&](size_t e) {
    char rel[32];
    std::snprintf(rel, sizeof rel, "%04zu.exr", e);
    Expected<Image> img = Error{"not computed"};
    try {  // the caller's work (OpenCV) must not leave the folder behind by throwing
      img = field(e);
    } catch (const std::exception& x) {
      img = Error{std::string("flow field ") + std::to_string(e) + ": " + x.what()};
    }
    if (!img) {
      errors[e] = img.message();
      return;
    }
    if (img->width != flow.width || img->height != flow.height || img->channels != 3) {
      errors[e] = "internal: flow field " + std::to_string(e) + " is " +
                  std::to_string(img->width) + "x" + std::to_string(img->height) + "x" +
                  std::to_string(img->channels);
      return;
    }
    for (float& v : img->pixels)
      if (!std::isfinite(v)) v = 0.0f;  // no motion where the estimate is not a number
    const fs::path path = tmp / rel;
    if (Status s = write_exr(path, *img, ExrPixelType::kHalf, /*sync=*/true); !s) {
      errors[e] = s.message();
      return;
    }
    auto sha = sha256_file(path);
    if (!sha) {
      errors[e] = sha.message();
      return;
    }
    std::error_code size_ec;
    flow.edges[e] = {edges[e].first, edges[e].second,
                     FileEntry{name + "/" + rel, fs::file_size(path, size_ec), *sha}};
  });
  for (const std::string& e : errors)
    if (!e.empty()) {
      fs::remove_all(tmp, ec);
      return Error{e};
    }
  fs::rename(tmp, dir, ec);
  if (ec) {
    fs::remove_all(tmp, ec);
    return make_error(dir.string(), "", "cannot rename the new flow fields into place");
  }
  std::optional<FlowFields> old = std::move(m.flow);
  m.flow = std::move(flow);
  if (Status s = write_file_atomic(file, manifest_to_json(m)); !s) {
    fs::remove_all(dir, ec);
    return s;
  }
  // The fields replaced: their folder, only when it is one this function writes (flow-<hex>,
  // a real directory directly in the package, holding every old field and nothing else the
  // manifest names).
  if (old && !old->edges.empty()) {
    const fs::path old_dir = fs::path(old->edges.front().entry.file).parent_path();
    const std::string d = old_dir.string();
    bool ours =
        d.size() > 5 && d.rfind("flow-", 0) == 0 && d != name &&
        std::all_of(d.begin() + 5, d.end(), [](char c) { return std::isxdigit(uint8_t(c)); });
    for (const FlowEdge& e : old->edges)
      ours = ours && fs::path(e.entry.file).parent_path() == old_dir;
    auto inside = [&](const std::string& f) { return fs::path(f).parent_path() == old_dir; };
    for (const LightSample& l : m.lights) ours = ours && !inside(l.file);
    if (m.ambient) ours = ours && !inside(m.ambient->file);
    if (m.depth) ours = ours && !inside(m.depth->file);
    if (ours && fs::is_directory(fs::symlink_status(package / old_dir, ec)))
      fs::remove_all(package / old_dir, ec);
  }
  return {};
}

namespace {

// The half-float pixels of an OpenEXR file read whole, whose header `h` was parsed from the
// same bytes (once: decode_exr_half would parse it again), into *img (its memory reused).
Status decode_half_into(const std::string& name, const std::vector<char>& data, const ExrHeader& h,
                        HalfImage* img) {
  img->width = h.width;
  img->height = h.height;
  img->channels = int(h.channels.size());
  img->pixels.resize(size_t(img->width) * img->height * img->channels);
  return decode_exr_pixels(name, data.data(), data.size(), h, h.channels, ExrType::kHalf,
                           img->pixels.data());
}

Expected<HalfImage> decode_half(const std::string& name, const std::vector<char>& data,
                                const ExrHeader& h) {
  HalfImage img;
  if (Status s = decode_half_into(name, data, h, &img); !s) return s.error();
  return img;
}

// What check_image_file reads into, one per thread, reused from file to file (a fresh image
// and file buffer each were a quarter of check's time: zeroed, then page-faulted in).
struct CheckScratch {
  std::vector<char> bytes;
  HalfImage image;
};

// Verifies one image file against its manifest entry; appends problems.
void check_image_file(const fs::path& root, const std::string& rel, const std::string& field,
                      uint64_t bytes, const std::string& sha, int width, int height,
                      const char* size_is, CheckScratch* scratch, std::vector<Problem>* out) {
  fs::path path = root / rel;
  std::error_code ec;
  if (!fs::is_regular_file(path, ec)) {
    out->push_back({rel, field + ".file", "missing file"});
    return;
  }
  // A symlink (or a path through one) that resolves outside the package is refused unread: a
  // check must not hash whatever the link points to elsewhere on the machine.
  {
    std::error_code ec_real, ec_base;
    const fs::path real = fs::weakly_canonical(path, ec_real),
                   base = fs::weakly_canonical(root, ec_base);
    if (ec_real || ec_base) {
      out->push_back(
          {rel, field + ".file", "cannot be resolved: " + (ec_real ? ec_real : ec_base).message()});
      return;
    }
    const auto rel_real = real.lexically_relative(base);
    if (rel_real.empty() || *rel_real.begin() == "..") {
      out->push_back({rel, field + ".file",
                      "is a link to a file outside the package (" + real.string() + "); not read"});
      return;
    }
  }
  // Read once when it has the manifest's size: hashed and decoded from memory.
  uint64_t size = 0;
  std::vector<char>* data = &scratch->bytes;
  if (Status s = read_exactly_into(path, bytes, &size, data); !s) {
    out->push_back({rel, field + ".file", s.message()});
    return;
  }
  if (size != bytes) {
    out->push_back({rel, field + ".bytes",
                    "file has " + std::to_string(size) + " bytes, manifest says " +
                        std::to_string(bytes) + (size < bytes ? " (truncated)" : "")});
  }
  auto digest = size == bytes ? Expected<std::string>(sha256_bytes(data->data(), data->size()))
                              : sha256_file(path);
  if (!digest)
    out->push_back({rel, field + ".file", digest.message()});
  else if (*digest != sha)
    out->push_back({rel, field + ".sha256", "does not match the file"});
  auto strip = [&](std::string m) {
    if (m.rfind(path.string(), 0) == 0) m = m.substr(path.string().size() + 2);
    return m;
  };
  // The header first: a file of the wrong size or channel count is never decoded.
  const bool exr = size == bytes && has_exr_magic(data->data(), data->size());
  Expected<ExrHeader> exr_header = Error{"not read"};
  if (exr) exr_header = decode_exr_header(path.string(), data->data(), data->size());
  auto header = !exr         ? read_image_header(path)
                : exr_header ? Expected<ImageHeader>(to_image_header(*exr_header))
                             : Expected<ImageHeader>(exr_header.error());
  if (!header) {
    out->push_back({rel, field + ".file", strip(header.message())});
    return;
  }
  if (header->width != width || header->height != height) {
    out->push_back({rel, field + ".file",
                    "wrong dimensions " + std::to_string(header->width) + "x" +
                        std::to_string(header->height) + ", " + size_is + " " +
                        std::to_string(width) + "x" + std::to_string(height)});
    return;
  }
  if (header->channels != 3) {
    out->push_back(
        {rel, field + ".file", std::to_string(header->channels) + " channels, expected 3 (RGB)"});
    return;
  }
  HalfImage* img = &scratch->image;
  if (exr) {
    if (Status s = decode_half_into(path.string(), *data, *exr_header, img); !s) {
      out->push_back({rel, field + ".file", strip(s.message())});
      return;
    }
  } else {
    auto read = read_half_image(path, int64_t(width) * height);
    if (!read) {
      out->push_back({rel, field + ".file", strip(read.message())});
      return;
    }
    *img = std::move(*read);
  }
  if (any_non_finite(img->pixels.data(), img->pixels.size()))
    out->push_back({rel, field + ".file", "contains NaN or infinite pixels"});
}

// A directory whose manifest.json declares format "vlight.dataset" (whatever else is wrong).
bool is_vlight_package(const fs::path& dir) {
  auto text = read_text_file(dir / "manifest.json", kMaxManifestBytes);
  if (!text) return false;
  json j = json::parse(*text, nullptr, /*allow_exceptions=*/false);
  return j.is_object() && j.contains("format") && j["format"] == kDatasetFormat;
}

}  // namespace

Status check_outside_packages(const fs::path& output, bool refuse_package_itself) {
  std::error_code ec;
  fs::path p = fs::weakly_canonical(fs::absolute(output, ec), ec);
  if (ec || p.empty()) return {};  // unresolvable: the write itself will say why
  if (refuse_package_itself && is_vlight_package(p))
    return Error{output.string() + ": is a package (frames are written to a file or a directory " +
                 "of their own)"};
  for (fs::path dir = p.parent_path(); !dir.empty(); dir = dir.parent_path()) {
    if (is_vlight_package(dir))
      return Error{output.string() + ": is inside the package " + dir.string() +
                   " (a package's files are written only by its writers; write elsewhere)"};
    if (dir == dir.root_path()) break;
  }
  return {};
}

Status check_package_destination(const fs::path& destination) {
  std::error_code ec;
  fs::path abs = fs::absolute(destination, ec);
  if (abs.filename().empty()) abs = abs.parent_path();
  // Only a vlight package is ever replaced: anything else at the destination is kept.
  if (fs::exists(abs, ec) && !is_vlight_package(abs))
    return make_error(destination.string(), "",
                      "exists and is not a vlight package; refusing to replace it");
  return {};
}

std::vector<Problem> check_package(const fs::path& package) {
  std::vector<Problem> problems;
  std::error_code ec;
  if (!fs::is_directory(package, ec)) {
    problems.push_back({package.string(), "", "is not a package directory"});
    return problems;
  }
  auto text = read_text_file(package / "manifest.json", kMaxManifestBytes);
  if (!text) {
    problems.push_back(
        {"manifest.json", "",
         fs::exists(package / "manifest.json") ? text.message() : std::string("missing file")});
    return problems;
  }
  Manifest m;
  problems = parse_manifest(*text, "manifest.json", &m);
  if (!problems.empty()) return problems;

  struct Item {
    std::string rel, field, sha;
    uint64_t bytes;
    int width, height;
  };
  std::vector<Item> items;
  const int w = m.camera.width, h = m.camera.height;
  for (size_t i = 0; i < m.lights.size(); ++i)
    items.push_back({m.lights[i].file, "lights[" + std::to_string(i) + "]", m.lights[i].sha256,
                     m.lights[i].bytes, w, h});
  if (m.ambient)
    items.push_back({m.ambient->file, "ambient", m.ambient->sha256, m.ambient->bytes, w, h});
  if (m.depth) items.push_back({m.depth->file, "depth", m.depth->sha256, m.depth->bytes, w, h});
  if (m.flow)
    for (size_t i = 0; i < m.flow->edges.size(); ++i) {
      const FileEntry& e = m.flow->edges[i].entry;
      items.push_back({e.file, "flow.edges[" + std::to_string(i) + "]", e.sha256, e.bytes,
                       m.flow->width, m.flow->height});
    }
  std::vector<std::vector<Problem>> per(items.size());
  tbb::enumerable_thread_specific<CheckScratch> scratch;
  tbb::parallel_for(size_t(0), items.size(), [&](size_t i) {
    check_image_file(package, items[i].rel, items[i].field, items[i].bytes, items[i].sha,
                     items[i].width, items[i].height,
                     items[i].field.rfind("flow.", 0) == 0 ? "the flow fields are" : "camera is",
                     &scratch.local(), &per[i]);
  });
  for (auto& p : per) problems.insert(problems.end(), p.begin(), p.end());
  return problems;
}

// ---------------------------------------------------------------------------------------------
// PackageWriter

struct PackageWriter::Impl {
  fs::path destination;
  std::optional<DestinationLock> lock;  // held from begin() until the writer is gone
  fs::path tmp;
  TemporaryHold hold;  // on tmp: marks it a live writer's
  Manifest manifest;
  std::vector<bool> written;
  std::mutex mutex;
  bool committed = false;

  ~Impl() {
    if (!committed && !tmp.empty()) {
      std::error_code ec;
      fs::remove_all(tmp, ec);
    }
  }

  Status write_entry(const Image& image, const std::string& rel, FileEntry* entry) {
    const Camera& c = manifest.camera;
    if (image.width != c.width || image.height != c.height || image.channels != 3)
      return make_error((destination / rel).string(), "",
                        "image is " + std::to_string(image.width) + "x" +
                            std::to_string(image.height) + "x" + std::to_string(image.channels) +
                            ", the package camera is " + std::to_string(c.width) + "x" +
                            std::to_string(c.height) + "x3");
    for (float v : image.pixels)
      if (!std::isfinite(v))
        return make_error((destination / rel).string(), "", "image contains NaN or infinity");
    fs::path path = tmp / rel;
    Status s = write_exr(path, image, ExrPixelType::kHalf, /*sync=*/true);
    if (!s) return s;
    std::error_code ec;
    entry->file = rel;
    entry->bytes = fs::file_size(path, ec);
    auto sha = sha256_file(path);
    if (!sha) return sha.error();
    entry->sha256 = *sha;
    return {};
  }
};

PackageWriter::PackageWriter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
PackageWriter::PackageWriter(PackageWriter&&) noexcept = default;
PackageWriter& PackageWriter::operator=(PackageWriter&&) noexcept = default;
PackageWriter::~PackageWriter() = default;

Expected<PackageWriter> PackageWriter::begin(const fs::path& destination, Manifest manifest) {
  const std::string dest = destination.string();
  if (manifest.lights.empty()) return make_error(dest, "lights", "no lights to write");
  if (manifest.lights.size() > size_t(kMaxLights))
    return make_error(dest, "lights", "more than " + std::to_string(kMaxLights) + " lights");
  if (manifest.camera.width <= 0 || manifest.camera.height <= 0)
    return make_error(dest, "camera", "no image size");
  {
    std::vector<Problem> problems;
    check_light_coordinates(manifest, std::vector<bool>(manifest.lights.size(), true), dest,
                            &problems);
    if (!problems.empty()) return Error{problems[0].to_string()};
  }
  std::error_code ec;
  fs::path abs = fs::absolute(destination, ec);
  if (abs.filename().empty()) abs = abs.parent_path();
  fs::create_directories(abs.parent_path(), ec);
  if (ec) return make_error(abs.parent_path().string(), "", "cannot be created: " + ec.message());
  // The lock first, then what is at the destination: another writer cannot change it between.
  auto lock = DestinationLock::acquire(destination);
  if (!lock) return lock.error();
  if (Status s = check_package_destination(destination); !s) return s.error();
  remove_dead_temporaries(abs.parent_path());  // a killed writer's, under this lock
  auto impl = std::make_unique<Impl>();
  impl->lock = std::move(*lock);
  impl->destination = abs;
  impl->tmp = temporary_sibling(abs);
  fs::create_directories(impl->tmp / "images", ec);
  if (ec)
    return make_error(dest, "",
                      "its temporary copy " + impl->tmp.filename().string() +
                          " cannot be created: " + ec.message());
  impl->hold = TemporaryHold(impl->tmp);
  manifest.version = kDatasetVersion;
  for (size_t i = 0; i < manifest.lights.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "images/%04zu.exr", i);
    manifest.lights[i].file = name;
    manifest.lights[i].id = int(i);
  }
  manifest.ambient.reset();
  manifest.depth.reset();
  manifest.flow.reset();
  impl->written.assign(manifest.lights.size(), false);
  impl->manifest = std::move(manifest);
  return PackageWriter(std::move(impl));
}

const fs::path& PackageWriter::temporary_directory() const { return impl_->tmp; }

Status PackageWriter::add_image(int index, const Image& image) {
  if (index < 0 || size_t(index) >= impl_->manifest.lights.size())
    return make_error(impl_->destination.string(), "lights", "image index out of range");
  FileEntry e;
  Status s = impl_->write_entry(image, impl_->manifest.lights[index].file, &e);
  if (!s) return s;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->manifest.lights[index].bytes = e.bytes;
  impl_->manifest.lights[index].sha256 = e.sha256;
  impl_->written[index] = true;
  return {};
}

Status PackageWriter::add_image_file(int index, const fs::path& exr) {
  Impl& im = *impl_;
  if (index < 0 || size_t(index) >= im.manifest.lights.size())
    return make_error(im.destination.string(), "lights", "image index out of range");
  auto header = read_image_header(exr);
  if (!header) return header.error();
  if (header->width != im.manifest.camera.width || header->height != im.manifest.camera.height ||
      header->channels != 3 || header->format != "openexr")
    return make_error(exr.string(), "",
                      "not a " + std::to_string(im.manifest.camera.width) + "x" +
                          std::to_string(im.manifest.camera.height) + " RGB OpenEXR file");
  const fs::path target = im.tmp / im.manifest.lights[index].file;
  std::error_code ec;
  fs::remove(target, ec);
  fs::create_hard_link(exr, target, ec);
  if (ec) {
    ec.clear();
    fs::copy_file(exr, target, ec);
    if (ec) return make_error(target.string(), "", "cannot be written: " + ec.message());
    fsync_path(target);
  }
  auto sha = sha256_file(target);
  if (!sha) return sha.error();
  std::lock_guard<std::mutex> lock(im.mutex);
  im.manifest.lights[index].bytes = fs::file_size(target, ec);
  im.manifest.lights[index].sha256 = *sha;
  im.written[index] = true;
  return {};
}

Status PackageWriter::set_ambient(const Image& image) {
  FileEntry e;
  Status s = impl_->write_entry(image, "ambient.exr", &e);
  if (!s) return s;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->manifest.ambient = e;
  return {};
}

Status PackageWriter::set_depth(const Image& depth) {
  if (depth.channels != 1 && depth.channels != 3)
    return make_error((impl_->destination / "depth.exr").string(), "",
                      "depth: one or three channels");
  Image rgb(depth.width, depth.height, 3);
  for (size_t p = 0; p < size_t(depth.width) * depth.height; ++p) {
    const float d = depth.pixels[p * depth.channels];
    for (int c = 0; c < 3; ++c) rgb.pixels[p * 3 + c] = std::isfinite(d) && d > 0 ? d : 0.0f;
  }
  FileEntry e;
  Status s = impl_->write_entry(rgb, "depth.exr", &e);
  if (!s) return s;
  std::lock_guard<std::mutex> lock(impl_->mutex);
  impl_->manifest.depth = e;
  return {};
}

Status PackageWriter::commit() {
  Impl& im = *impl_;
  const std::string dest = im.destination.string();
  if (im.committed) return make_error(dest, "", "already committed");
  for (size_t i = 0; i < im.written.size(); ++i)
    if (!im.written[i])
      return make_error(dest, "lights[" + std::to_string(i) + "]", "no image was written");
  if (Status s = write_file_atomic(im.tmp / "manifest.json", manifest_to_json(im.manifest)); !s)
    return s;
  fsync_path(im.tmp / "images");
  fsync_path(im.tmp);
  std::error_code ec;
  if (fs::exists(im.destination, ec)) {
    // Swap atomically, then remove the old package (now at the temporary path).
    if (::renameat2(AT_FDCWD, im.tmp.c_str(), AT_FDCWD, im.destination.c_str(), RENAME_EXCHANGE) !=
        0)
      return make_error(
          dest, "", std::string("cannot replace the existing package: ") + std::strerror(errno));
    im.committed = true;
    fs::remove_all(im.tmp, ec);
  } else {
    if (::rename(im.tmp.c_str(), im.destination.c_str()) != 0)
      return make_error(dest, "",
                        std::string("cannot be renamed into place: ") + std::strerror(errno));
    im.committed = true;
  }
  fsync_path(im.destination.parent_path());
  return {};
}

// ---------------------------------------------------------------------------------------------
// Package

struct Package::Impl {
  fs::path path;
  Manifest manifest;
  struct Slot {
    std::mutex mutex;
    std::unique_ptr<HalfImage> image;  // null: not loaded, or evicted
    std::string error;                 // sticky: a file that failed once is not read again
    std::once_flag once;               // the computed ambient (no ambient.exr) only
    std::atomic<uint64_t> last_use{0};
  };
  std::vector<std::unique_ptr<Slot>> slots;  // lights, then the ambient view and the depth map
  std::vector<std::atomic<bool>> loaded;
  // The light images' cache (the ambient view, depth map and flow fields are kept): bytes
  // held, the budget (0: none), frames in flight (nothing is evicted while one is) and the
  // use clock.
  std::atomic<uint64_t> cached_bytes{0}, clock{0};
  std::atomic<uint64_t> budget{0};
  std::atomic<int> frames{0};
  std::atomic<uint64_t> evictions{0};
  std::atomic<uint64_t> peak_bytes{0};  // the most cached_bytes has been
  std::mutex evict_mutex;

  // Evicts light images, lowest `score` first (default: least recently used), until the cache
  // is within the budget; stops as soon as a frame is in flight.
  void trim(const std::function<double(int)>& score) {
    const uint64_t b = budget;
    if (b == 0 || cached_bytes <= b || frames > 0) return;
    std::lock_guard<std::mutex> lock(evict_mutex);
    std::vector<std::pair<double, int>> order;
    for (int i = 0; i < int(manifest.lights.size()); ++i)
      if (loaded[size_t(i)])
        order.push_back({score ? score(i) : double(slots[size_t(i)]->last_use.load()), i});
    std::sort(order.begin(), order.end());
    for (const auto& [unused, i] : order) {
      if (cached_bytes <= b) break;
      Slot& s = *slots[size_t(i)];
      std::lock_guard<std::mutex> slot_lock(s.mutex);
      // Checked under the slot's lock: a frame takes `frames` before it asks for any image.
      if (frames > 0) break;
      if (!s.image) continue;
      cached_bytes -= s.image->bytes();
      s.image.reset();
      loaded[size_t(i)] = false;
      ++evictions;
    }
  }

  // Reads one image of the package: its SHA-256 against the manifest, its header against the
  // camera, and only then decodes it. Corrupt bytes are never used.
  Expected<HalfImage> read_package_image(const fs::path& file, const std::string& sha256,
                                         uint64_t expected_bytes, const std::string& field,
                                         int width, int height) const {
    // Read once: hashed, then its header checked, then decoded, from memory.
    uint64_t size = 0;
    auto data = read_exactly(file, expected_bytes, &size);
    if (!data) return data.error();
    // Another size cannot have the manifest's hash either: the file is not the one listed.
    if (size != expected_bytes || sha256_bytes(data->data(), data->size()) != sha256)
      return make_error(file.string(), field + ".sha256",
                        "does not match the file (run vlight check)");
    if (!has_exr_magic(data->data(), data->size()))
      return make_error(file.string(), "", "is not an OpenEXR file (run vlight check)");
    auto header = decode_exr_header(file.string(), data->data(), data->size());
    if (!header) return header.error();
    const int channels = int(header->channels.size());
    if (header->width != width || header->height != height || channels != 3)
      return Error{file.string() + ": is " + std::to_string(header->width) + "x" +
                   std::to_string(header->height) + "x" + std::to_string(channels) +
                   (field.rfind("flow.", 0) == 0 ? ", the package's flow fields are "
                                                 : ", the package camera is ") +
                   std::to_string(width) + "x" + std::to_string(height) + "x3"};
    return decode_half(file.string(), *data, *header);
  }

  // `width` 0: the camera's size.
  Expected<const HalfImage*> load(size_t i, const FileEntry& entry, const std::string& field,
                                  int width = 0, int height = 0) {
    Slot& s = *slots[i];
    s.last_use = ++clock;
    std::lock_guard<std::mutex> lock(s.mutex);
    if (s.image) return s.image.get();
    if (!s.error.empty()) return Error{s.error};
    auto img = read_package_image(path / entry.file, entry.sha256, entry.bytes, field,
                                  width ? width : manifest.camera.width,
                                  width ? height : manifest.camera.height);
    if (!img) {
      s.error = img.message();
      return Error{s.error};
    }
    // Non-finite pixels would poison the blend: zero them (vlight check reports them).
    if (any_non_finite(img->pixels.data(), img->pixels.size()))
      for (auto& h : img->pixels)
        if ((h & 0x7c00) == 0x7c00) h = 0;
    s.image = std::make_unique<HalfImage>(std::move(*img));
    if (i < manifest.lights.size()) {
      const uint64_t now = cached_bytes += s.image->bytes();
      uint64_t peak = peak_bytes;
      while (now > peak && !peak_bytes.compare_exchange_weak(peak, now)) {
      }
    }
    loaded[i] = true;
    return s.image.get();
  }
};

Package::Package(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Package::Package(Package&&) noexcept = default;
Package& Package::operator=(Package&&) noexcept = default;
Package::~Package() = default;

Expected<Package> Package::open(const fs::path& package) {
  const std::string p = package.string();
  std::error_code ec;
  if (!fs::is_directory(package, ec)) return make_error(p, "", "is not a package directory");
  auto text = read_text_file(package / "manifest.json", kMaxManifestBytes);
  if (!text) return text.error();
  auto impl = std::make_unique<Impl>();
  auto problems = parse_manifest(*text, (package / "manifest.json").string(), &impl->manifest);
  if (!problems.empty()) {
    std::string m = problems[0].to_string();
    if (problems.size() > 1)
      m += " (and " + std::to_string(problems.size() - 1) + " more; run vlight check)";
    return Error{m};
  }
  impl->path = package;
  const Manifest& m = impl->manifest;
  auto check_size = [&](const std::string& rel, uint64_t bytes,
                        const std::string& field) -> Status {
    fs::path f = package / rel;
    if (!fs::is_regular_file(f, ec)) return make_error(f.string(), field, "missing file");
    uint64_t size = fs::file_size(f, ec);
    if (size != bytes)
      return make_error(f.string(), field,
                        "file has " + std::to_string(size) + " bytes, manifest says " +
                            std::to_string(bytes) + (size < bytes ? " (truncated)" : ""));
    return {};
  };
  for (size_t i = 0; i < m.lights.size(); ++i) {
    Status s = check_size(m.lights[i].file, m.lights[i].bytes, "lights[" + std::to_string(i) + "]");
    if (!s) return s.error();
  }
  if (m.ambient) {
    Status s = check_size(m.ambient->file, m.ambient->bytes, "ambient");
    if (!s) return s.error();
  }
  if (m.depth) {
    Status s = check_size(m.depth->file, m.depth->bytes, "depth");
    if (!s) return s.error();
  }
  // The flow fields are derived data: a missing or damaged one is the flow method's error, when
  // it reads it (flow_field), not the package's.
  // The lights, the ambient view, the depth map, the flow fields.
  size_t n = m.lights.size() + 2 + (m.flow ? m.flow->edges.size() : 0);
  impl->slots.resize(n);
  for (auto& s : impl->slots) s = std::make_unique<Impl::Slot>();
  impl->loaded = std::vector<std::atomic<bool>>(n);
  return Package(std::move(impl));
}

const Manifest& Package::manifest() const { return impl_->manifest; }
const fs::path& Package::path() const { return impl_->path; }
int Package::size() const { return int(impl_->manifest.lights.size()); }
bool Package::is_loaded(int index) const {
  return index >= 0 && index < size() && impl_->loaded[index];
}

bool Package::ambient_loaded() const { return impl_->loaded[impl_->manifest.lights.size()]; }

Expected<const HalfImage*> Package::image(int index) const {
  if (index < 0 || index >= size())
    return make_error(impl_->path.string(), "lights",
                      "index " + std::to_string(index) + " out of range");
  const LightSample& l = impl_->manifest.lights[index];
  return impl_->load(size_t(index), FileEntry{l.file, l.bytes, l.sha256},
                     "lights[" + std::to_string(index) + "]");
}

Expected<const HalfImage*> Package::flow_field(int edge) const {
  Impl& im = *impl_;
  if (!im.manifest.flow || edge < 0 || edge >= int(im.manifest.flow->edges.size()))
    return make_error(im.path.string(), "flow.edges", "no flow field " + std::to_string(edge));
  const FlowFields& f = *im.manifest.flow;
  return im.load(im.manifest.lights.size() + 2 + size_t(edge), f.edges[size_t(edge)].entry,
                 "flow.edges[" + std::to_string(edge) + "]", f.width, f.height);
}

Expected<const HalfImage*> Package::depth() const {
  Impl& im = *impl_;
  if (!im.manifest.depth) return static_cast<const HalfImage*>(nullptr);
  return im.load(im.manifest.lights.size() + 1, *im.manifest.depth, "depth");
}

Expected<const HalfImage*> Package::ambient() const {
  Impl& im = *impl_;
  const size_t slot = im.manifest.lights.size();
  if (im.manifest.ambient) return im.load(slot, *im.manifest.ambient, "ambient");
  // No ambient photograph: the mean of all images ("a dim average", DESIGN.md).
  Impl::Slot& s = *im.slots[slot];
  std::call_once(s.once, [&] {
    const FrameScope scope(*this);  // the cached images it sums are not evicted meanwhile
    const Camera& c = im.manifest.camera;
    std::vector<float> sum(size_t(c.width) * c.height * 3, 0.0f);
    for (int i = 0; i < size(); ++i) {
      // Images not loaded yet are read, summed and dropped, not kept in the cache.
      HalfImage streamed;
      const HalfImage* img = nullptr;
      Expected<const HalfImage*> cached =
          is_loaded(i) ? image(i)
                       : Expected<const HalfImage*>(static_cast<const HalfImage*>(nullptr));
      if (!cached) {
        s.error = cached.message();
        return;
      }
      if (*cached) {
        img = *cached;
      } else {
        const LightSample& l = im.manifest.lights[i];
        auto r = im.read_package_image(im.path / l.file, l.sha256, l.bytes,
                                       "lights[" + std::to_string(i) + "]",
                                       im.manifest.camera.width, im.manifest.camera.height);
        if (!r) {
          s.error = r.message();
          return;
        }
        streamed = std::move(*r);
        img = &streamed;
      }
      const auto& px = img->pixels;
      tbb::parallel_for(tbb::blocked_range<size_t>(0, sum.size(), 1 << 16), [&](auto r) {
        for (size_t j = r.begin(); j < r.end(); ++j) {
          const float v = half_to_float(px[j]);
          if (std::isfinite(v)) sum[j] += v;
        }
      });
    }
    auto mean = std::make_unique<HalfImage>();
    mean->width = c.width;
    mean->height = c.height;
    mean->channels = 3;
    mean->pixels.resize(sum.size());
    const float inv = 1.0f / float(size());
    for (size_t j = 0; j < sum.size(); ++j) mean->pixels[j] = float_to_half(sum[j] * inv);
    s.image = std::move(mean);
    im.loaded[slot] = true;
  });
  if (!s.error.empty()) return Error{s.error};
  return s.image.get();
}

Package::FrameScope::FrameScope(const Package& package) : package_(&package) {
  ++package.impl_->frames;
}

Package::FrameScope::~FrameScope() {
  if (--package_->impl_->frames == 0) package_->impl_->trim({});
}

void Package::set_cache_budget(uint64_t bytes) {
  impl_->budget = bytes;
  impl_->trim({});
}
uint64_t Package::cache_budget() const { return impl_->budget; }
uint64_t Package::cache_bytes() const { return impl_->cached_bytes; }
uint64_t Package::evictions() const { return impl_->evictions; }
uint64_t Package::cache_peak_bytes() const { return impl_->peak_bytes; }
uint64_t Package::image_bytes() const {
  const Camera& c = impl_->manifest.camera;
  return uint64_t(c.width) * uint64_t(c.height) * 3 * sizeof(uint16_t);
}
void Package::trim(const std::function<double(int)>& score) const { impl_->trim(score); }

uint64_t default_cache_budget() {
  // A quarter of the machine's memory (sysconf: physical pages), at least 256 MiB.
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  const uint64_t ram = pages > 0 && page > 0 ? uint64_t(pages) * uint64_t(page) : 0;
  return std::max<uint64_t>(ram / 4, uint64_t(256) << 20);
}

}  // namespace vlight::lightfield
