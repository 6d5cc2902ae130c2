// Scenes for the synthetic capture: a pinhole camera, built-in primitives and OBJ meshes with
// Lambert + glossy (normalised Blinn-Phong) materials. JSON format "vlight.scene" version 1;
// samples/sample_scene.json is the embedded default (an object with self-shadowing and a
// glossy part, on a floor in front of a back wall), samples/dome_scene.json the embedded dome
// benchmark (relief on a base plate facing the camera, for directional captures).
#pragma once

#include <filesystem>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/types.h"

namespace vlight::capture {

struct Material {
  std::string name;
  glm::dvec3 albedo{0.8};    // diffuse reflectance, linear RGB in [0, 1]
  glm::dvec3 specular{0.0};  // glossy lobe weight, linear RGB
  double shininess = 50.0;   // Blinn-Phong exponent
};

struct Shape {
  enum class Kind { kPlane, kBox, kSphere, kMesh };
  Kind kind = Kind::kBox;
  int material = 0;
  // plane: a rectangle with centre, unit normal, in-plane `u` axis, half sizes (size.x, size.y)
  // box: centre, half sizes, rotation (Euler degrees XYZ)
  // sphere: centre, radius
  // mesh: OBJ file (relative to the scene file), translation, uniform scale, rotation
  glm::dvec3 center{0.0};
  glm::dvec3 normal{0.0, 0.0, -1.0};
  glm::dvec3 u_axis{1.0, 0.0, 0.0};
  glm::dvec3 size{1.0};
  glm::dvec3 rotation_deg{0.0};
  double radius = 0.1;
  double scale = 1.0;
  std::filesystem::path file;
};

struct Scene {
  lightfield::Camera camera;
  glm::dvec3 object_center{0.0, 0.0, 1.8};
  // Radiant intensity of a captured point light (W/sr-like units): a white Lambert surface of
  // albedo 1 facing a light at distance r has radiance intensity / (pi r^2).
  double light_intensity = 10.0;
  int samples_per_pixel = 1;  // stratified, per axis squared: 1, 4, 9, ...
  // Radiance of the world's ambient light (the geometry-based modes' A layer): albedo x level.
  double ambient_level = 0.05;
  std::vector<Material> materials;
  std::vector<Shape> shapes;
  std::filesystem::path source;  // where it was loaded from (empty for an embedded scene)
  // With an empty source: which embedded scene ("sample", "dome"; scenes built in code too).
  std::string embedded = "sample";
};

// How messages name the scene: its file, or "NAME_scene.json (embedded)".
std::string scene_file_name(const Scene& scene);

// Rotation for Euler angles in degrees: about X first, then Y, then Z (R = Rz * Ry * Rx), as
// boxes and meshes are turned.
glm::dmat3 rotation_xyz_deg(const glm::dvec3& deg);

Expected<Scene> load_scene(const std::filesystem::path& file);
Expected<Scene> parse_scene(const std::string& json_text, const std::filesystem::path& source);
// The embedded sample scene (samples/sample_scene.json, built into the binary).
Scene sample_scene();
// The sample scene resized to width x height (same field of view).
Scene sample_scene(int width, int height);
// The embedded dome scene (samples/dome_scene.json): a 0.3 m base plate facing the camera with
// boxes, a pillar, bumps and a glossy sphere on it that cast shadows at low elevations.
Scene dome_scene();
// The dome scene resized to width x height (same field of view).
Scene dome_scene(int width, int height);
// `scene` with its camera resized to width x height: the same vertical field of view and pose.
Scene resized(Scene scene, int width, int height);
// A command line's scene: "sample" or "dome" (the embedded scenes), else a scene file (a file
// named like them: give a path, ./dome).
Expected<Scene> load_scene_or_embedded(const std::string& name_or_file);

}  // namespace vlight::capture
