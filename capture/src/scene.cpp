// The "vlight.scene" v1 parser and the embedded scenes (sample, dome).
//
// Schema (every object may also hold a "comment" string):
//   format "vlight.scene", version 1, description (string, optional)
//   camera {width, height, fov_y_deg, rig_to_camera (optional 4x4 rows, rigid)}
//   object_center [x,y,z], light_intensity (> 0), samples_per_pixel (1, 4, 9, ... <= 256),
//   ambient_level (>= 0, optional: the geometry-based modes' ambient light, default 0.05)
//   materials [{name, albedo (number | [r,g,b] in [0,1]), specular (same), shininess (> 0)}]
//   shapes [{type: plane  {center, normal, u_axis (optional), size [half u, half v]}
//                  box    {center, size [half x, y, z], rotation_deg (optional)}
//                  sphere {center, radius}
//                  mesh   {file (relative to the scene file), translation, scale, rotation_deg},
//            material: a material's name, name (optional label)}]
#include "vlight/capture/scene.h"

#include <algorithm>
#include <cassert>
#include <cmath>
#include <cstdint>
#include <initializer_list>
#include <map>
#include <nlohmann/json.hpp>

#include "dome_scene_json.h"
#include "sample_scene_json.h"
#include "vlight/lightfield/detail/json_reader.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/limits.h"

namespace vlight::capture {
namespace {

using nlohmann::json;

constexpr const char* kSceneFormat = "vlight.scene";
constexpr int kSceneVersion = 1;
constexpr int64_t kMaxSceneBytes = int64_t{64} << 20;
constexpr int kMaxSamplesPerPixel = 256;
constexpr size_t kMaxShapes = 100000;
constexpr size_t kMaxMaterials = 10000;
constexpr double kMaxShininess = 1e5;

#define VLIGHT_TRY(expr)                       \
  do {                                         \
    Status status_ = (expr);                   \
    if (!status_.ok()) return status_.error(); \
  } while (0)

using Reader = lightfield::detail::JsonReader;  // the one JSON reader (detail/json_reader.h)

Status parse_camera(const Reader& r, const json& cam, double* fov_y_deg,
                    lightfield::Camera* camera) {
  const std::string f = "camera";
  VLIGHT_TRY(r.keys(cam, f, {"width", "height", "fov_y_deg", "rig_to_camera"}));
  int64_t w = 0, h = 0;
  VLIGHT_TRY(r.integer(cam, "width", f, &w, true, 1, kMaxImageDimension));
  VLIGHT_TRY(r.integer(cam, "height", f, &h, true, 1, kMaxImageDimension));
  if (w * h > kMaxImagePixels) {
    return r.error(f, std::to_string(w) + "x" + std::to_string(h) + " is more than " +
                          std::to_string(kMaxImagePixels) + " pixels");
  }
  double fov = 0.0;
  VLIGHT_TRY(r.number(cam, "fov_y_deg", f, &fov, true));
  if (!(fov > 0.0 && fov < 180.0)) return r.error(f + ".fov_y_deg", "must be in (0, 180)");
  *fov_y_deg = fov;
  *camera = lightfield::Camera::from_fov(int(w), int(h), fov);
  if (cam.contains("rig_to_camera")) {
    const std::string fm = f + ".rig_to_camera";
    const json& m = cam["rig_to_camera"];
    if (!m.is_array() || m.size() != 4) return r.error(fm, "must be 4 rows of 4 numbers");
    glm::dmat4 t(1.0);
    for (int row = 0; row < 4; ++row) {
      const json& rj = m[size_t(row)];
      if (!rj.is_array() || rj.size() != 4) return r.error(fm, "must be 4 rows of 4 numbers");
      for (int col = 0; col < 4; ++col) {
        const json& e = rj[size_t(col)];
        const std::string fe = fm + "[" + std::to_string(row) + "][" + std::to_string(col) + "]";
        if (!e.is_number()) return r.error(fe, "not a number");
        const double d = e.get<double>();
        if (!std::isfinite(d)) return r.error(fe, "not a finite number");
        t[col][row] = d;  // glm is column-major; the JSON lists rows
      }
    }
    const glm::dmat3 rot(t);
    const glm::dmat3 err = glm::transpose(rot) * rot - glm::dmat3(1.0);
    double max_err = 0.0;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) max_err = std::max(max_err, std::abs(err[i][j]));
    if (max_err > 1e-6 || glm::determinant(rot) < 0.0 ||
        glm::dvec4(t[0][3], t[1][3], t[2][3], t[3][3]) != glm::dvec4(0, 0, 0, 1)) {
      return r.error(fm, "not a rigid transform (rotation rows orthonormal, last row 0 0 0 1)");
    }
    camera->rig_to_camera = t;
  }
  return {};
}

Status parse_material(const Reader& r, const json& m, const std::string& f, Material* out) {
  if (!m.is_object()) return r.error(f, "must be an object");
  VLIGHT_TRY(r.keys(m, f, {"name", "albedo", "specular", "shininess"}));
  VLIGHT_TRY(r.string(m, "name", f, &out->name));
  if (out->name.empty()) return r.error(f + ".name", "must be a non-empty string");
  VLIGHT_TRY(r.vec3(m, "albedo", f, &out->albedo, false, true));
  VLIGHT_TRY(r.vec3(m, "specular", f, &out->specular, false, true));
  for (int i = 0; i < 3; ++i) {
    if (out->albedo[i] < 0.0 || out->albedo[i] > 1.0) {
      return r.error(f + ".albedo", "must be in [0, 1]");
    }
    if (out->specular[i] < 0.0 || out->specular[i] > 1.0) {
      return r.error(f + ".specular", "must be in [0, 1]");
    }
  }
  VLIGHT_TRY(r.number(m, "shininess", f, &out->shininess, false));
  if (!(out->shininess > 0.0 && out->shininess <= kMaxShininess)) {
    return r.error(f + ".shininess", "must be in (0, 1e5]");
  }
  return {};
}

Status parse_shape(const Reader& r, const json& s, const std::string& f,
                   const std::map<std::string, int>& materials,
                   const std::filesystem::path& base_dir, Shape* out) {
  if (!s.is_object()) return r.error(f, "must be an object");
  if (!s.contains("type") || !s["type"].is_string()) {
    return r.error(f + ".type", "must be one of plane, box, sphere, mesh");
  }
  const std::string type = s["type"].get<std::string>();
  if (!s.contains("material") || !s["material"].is_string()) {
    return r.error(f + ".material", "must be a material's name");
  }
  const auto mat = materials.find(s["material"].get<std::string>());
  if (mat == materials.end()) {
    return r.error(f + ".material",
                   "unknown material \"" + s["material"].get<std::string>() + "\"");
  }
  out->material = mat->second;

  auto positive = [&](double v, const char* key) -> Status {
    if (!(v > 0.0)) return r.error(f + "." + key, "must be > 0");
    return {};
  };
  if (type == "plane") {
    out->kind = Shape::Kind::kPlane;
    VLIGHT_TRY(r.keys(s, f, {"type", "material", "name", "center", "normal", "u_axis", "size"}));
    VLIGHT_TRY(r.vec3(s, "center", f, &out->center, true));
    VLIGHT_TRY(r.vec3(s, "normal", f, &out->normal, true));
    const double len = glm::length(out->normal);
    if (!(len > 1e-12)) return r.error(f + ".normal", "must not be zero");
    out->normal /= len;
    const bool has_u = s.contains("u_axis");
    if (has_u) {
      VLIGHT_TRY(r.vec3(s, "u_axis", f, &out->u_axis, true));
    } else {
      // Any in-plane axis: the world axis least aligned with the normal, projected.
      const glm::dvec3 a = glm::abs(out->normal);
      out->u_axis = a.x <= a.y && a.x <= a.z ? glm::dvec3(1, 0, 0)
                    : a.y <= a.z             ? glm::dvec3(0, 1, 0)
                                             : glm::dvec3(0, 0, 1);
    }
    glm::dvec3 u = out->u_axis - glm::dot(out->u_axis, out->normal) * out->normal;
    const double ulen = glm::length(u);
    if (!(ulen > 1e-9 * std::max(1.0, glm::length(out->u_axis)))) {
      return r.error(f + ".u_axis", "must not be zero or parallel to the normal");
    }
    out->u_axis = u / ulen;
    double half[2] = {0, 0};
    VLIGHT_TRY(r.numbers(s, "size", f, 2, half, true, false));
    if (!(half[0] > 0.0 && half[1] > 0.0)) return r.error(f + ".size", "must be > 0");
    out->size = glm::dvec3(half[0], half[1], 0.0);
  } else if (type == "box") {
    out->kind = Shape::Kind::kBox;
    VLIGHT_TRY(r.keys(s, f, {"type", "material", "name", "center", "size", "rotation_deg"}));
    VLIGHT_TRY(r.vec3(s, "center", f, &out->center, true));
    VLIGHT_TRY(r.vec3(s, "size", f, &out->size, true, true));
    if (!(out->size.x > 0.0 && out->size.y > 0.0 && out->size.z > 0.0)) {
      return r.error(f + ".size", "must be > 0");
    }
    VLIGHT_TRY(r.vec3(s, "rotation_deg", f, &out->rotation_deg, false));
  } else if (type == "sphere") {
    out->kind = Shape::Kind::kSphere;
    VLIGHT_TRY(r.keys(s, f, {"type", "material", "name", "center", "radius"}));
    VLIGHT_TRY(r.vec3(s, "center", f, &out->center, true));
    VLIGHT_TRY(r.number(s, "radius", f, &out->radius, true));
    VLIGHT_TRY(positive(out->radius, "radius"));
  } else if (type == "mesh") {
    out->kind = Shape::Kind::kMesh;
    VLIGHT_TRY(
        r.keys(s, f, {"type", "material", "name", "file", "translation", "scale", "rotation_deg"}));
    std::string file_name;
    VLIGHT_TRY(r.string(s, "file", f, &file_name));
    if (file_name.empty()) return r.error(f + ".file", "must be a non-empty string (an OBJ file)");
    const std::filesystem::path file = file_name;
    out->file = file.is_absolute() ? file : base_dir / file;
    out->center = glm::dvec3(0.0);
    VLIGHT_TRY(r.vec3(s, "translation", f, &out->center, false));
    VLIGHT_TRY(r.number(s, "scale", f, &out->scale, false));
    VLIGHT_TRY(positive(out->scale, "scale"));
    VLIGHT_TRY(r.vec3(s, "rotation_deg", f, &out->rotation_deg, false));
  } else {
    return r.error(f + ".type", "unknown type \"" + type + "\" (known: plane, box, sphere, mesh)");
  }
  return {};
}

// `embedded`: the embedded scene's name, used when `source` is empty.
Expected<Scene> parse_scene_impl(const std::string& json_text, const std::filesystem::path& source,
                                 const std::string& embedded, double* fov_y_deg) {
  const Reader r(source.empty() ? embedded + "_scene.json (embedded)" : source.string());
  auto parsed = r.parse(json_text);
  if (!parsed) return parsed.error();
  const json& doc = *parsed;
  try {
    if (!doc.contains("format") || !doc["format"].is_string() || doc["format"] != kSceneFormat) {
      return r.error("format", std::string("must be \"") + kSceneFormat + "\"");
    }
    int64_t version = 0;
    VLIGHT_TRY(r.integer(doc, "version", "", &version, true, INT64_MIN, INT64_MAX));
    if (version > kSceneVersion) {
      return r.error("version", std::to_string(version) + " is newer than this build reads (" +
                                    std::to_string(kSceneVersion) + ")");
    }
    if (version < 1) return r.error("version", "must be >= 1");
    VLIGHT_TRY(
        r.keys(doc, "",
               {"format", "version", "description", "camera", "object_center", "light_intensity",
                "samples_per_pixel", "ambient_level", "materials", "shapes"}));

    Scene scene;
    scene.source = source;
    scene.embedded = embedded;
    const json* cam = nullptr;
    VLIGHT_TRY(r.object(doc, "camera", "", &cam));
    VLIGHT_TRY(parse_camera(r, *cam, fov_y_deg, &scene.camera));
    VLIGHT_TRY(r.vec3(doc, "object_center", "", &scene.object_center, false));
    VLIGHT_TRY(r.number(doc, "light_intensity", "", &scene.light_intensity, false));
    if (!(scene.light_intensity > 0.0)) return r.error("light_intensity", "must be > 0");
    VLIGHT_TRY(r.number(doc, "ambient_level", "", &scene.ambient_level, false));
    if (!(scene.ambient_level >= 0.0 && scene.ambient_level < 1e6))
      return r.error("ambient_level", "must be in [0, 1e6)");
    int64_t spp = scene.samples_per_pixel;
    VLIGHT_TRY(r.integer(doc, "samples_per_pixel", "", &spp, false, 1, kMaxSamplesPerPixel));
    const auto side = int64_t(std::lround(std::sqrt(double(spp))));
    if (side * side != spp) {
      return r.error("samples_per_pixel", "must be a square (1, 4, 9, ...)");
    }
    if (spp * scene.camera.width * scene.camera.height > kMaxImagePixels) {
      return r.error("samples_per_pixel",
                     "width x height x samples is more than " + std::to_string(kMaxImagePixels));
    }
    scene.samples_per_pixel = int(spp);

    if (!doc.contains("materials") || !doc["materials"].is_array() || doc["materials"].empty()) {
      return r.error("materials", "must be a non-empty array");
    }
    if (doc["materials"].size() > kMaxMaterials) return r.error("materials", "too many materials");
    std::map<std::string, int> by_name;
    for (size_t i = 0; i < doc["materials"].size(); ++i) {
      const std::string f = "materials[" + std::to_string(i) + "]";
      Material m;
      VLIGHT_TRY(parse_material(r, doc["materials"][i], f, &m));
      if (!by_name.emplace(m.name, int(i)).second) {
        return r.error(f + ".name", "duplicate material \"" + m.name + "\"");
      }
      scene.materials.push_back(std::move(m));
    }

    if (!doc.contains("shapes") || !doc["shapes"].is_array() || doc["shapes"].empty()) {
      return r.error("shapes", "must be a non-empty array");
    }
    if (doc["shapes"].size() > kMaxShapes) return r.error("shapes", "too many shapes");
    const std::filesystem::path base_dir =
        source.empty() ? std::filesystem::path() : source.parent_path();
    for (size_t i = 0; i < doc["shapes"].size(); ++i) {
      Shape s;
      VLIGHT_TRY(parse_shape(r, doc["shapes"][i], "shapes[" + std::to_string(i) + "]", by_name,
                             base_dir, &s));
      scene.shapes.push_back(std::move(s));
    }
    return scene;
  } catch (const std::exception& e) {  // defensive: nlohmann type errors, allocation
    return r.error("", std::string("cannot read: ") + e.what());
  }
}

// An embedded scene, resized to width x height (same field of view) when both are > 0.
Scene embedded_scene(const char* json_text, const std::string& name, int width, int height) {
  double fov = 0.0;
  auto parsed = parse_scene_impl(json_text, {}, name, &fov);
  assert(parsed.ok() && "the embedded scenes (samples/*_scene.json) must parse");
  Scene scene = std::move(parsed).value();
  if (width > 0 && height > 0) {
    assert(width <= kMaxImageDimension && height <= kMaxImageDimension);
    const glm::dmat4 rig_to_camera = scene.camera.rig_to_camera;
    scene.camera = lightfield::Camera::from_fov(std::clamp(width, 1, kMaxImageDimension),
                                                std::clamp(height, 1, kMaxImageDimension), fov);
    scene.camera.rig_to_camera = rig_to_camera;
  }
  return scene;
}

}  // namespace

std::string scene_file_name(const Scene& scene) {
  return scene.source.empty() ? scene.embedded + "_scene.json (embedded)" : scene.source.string();
}

Expected<Scene> parse_scene(const std::string& json_text, const std::filesystem::path& source) {
  double fov = 0.0;
  return parse_scene_impl(json_text, source, "sample", &fov);
}

Expected<Scene> load_scene(const std::filesystem::path& file) {
  auto text = lightfield::read_text_file(file, kMaxSceneBytes);
  if (!text) return text.error();
  return parse_scene(*text, file);
}

Scene sample_scene() { return embedded_scene(detail::kSampleSceneJson, "sample", 0, 0); }

Scene sample_scene(int width, int height) {
  assert(width >= 1 && height >= 1);
  return embedded_scene(detail::kSampleSceneJson, "sample", width, height);
}

Scene dome_scene() { return embedded_scene(detail::kDomeSceneJson, "dome", 0, 0); }

Scene dome_scene(int width, int height) {
  assert(width >= 1 && height >= 1);
  return embedded_scene(detail::kDomeSceneJson, "dome", width, height);
}

Scene resized(Scene scene, int width, int height) {
  const double fov_y = 2.0 * std::atan(0.5 * scene.camera.height / scene.camera.fy) * 180.0 / M_PI;
  const glm::dmat4 rig_to_camera = scene.camera.rig_to_camera;
  scene.camera = lightfield::Camera::from_fov(width, height, fov_y);
  scene.camera.rig_to_camera = rig_to_camera;
  return scene;
}

Expected<Scene> load_scene_or_embedded(const std::string& name_or_file) {
  if (name_or_file == "sample") return sample_scene();
  if (name_or_file == "dome") return dome_scene();
  if (name_or_file.empty())
    return make_error("", "scene", "empty (give \"sample\", \"dome\" or a scene file)");
  return load_scene(name_or_file);
}

}  // namespace vlight::capture
