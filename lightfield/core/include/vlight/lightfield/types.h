// The data model shared by every module (DESIGN.md "Data model").
//
// Rig frame (the default; a package may declare another): right-handed, metres, the camera's
// own optical frame convention: +X right in the image, +Y down in the image, +Z forward along
// the optical axis. The light plane is Z = 0; the camera sits at the grid centre looking along
// +Z; the object is about 1.8 m away. A flashlight usually stands at 0 < Z < 1.8 pointing +Z.
#pragma once

#include <array>
#include <cstdint>
#include <glm/glm.hpp>
#include <optional>
#include <string>

#include "vlight/lightfield/limits.h"

namespace vlight::lightfield {

// Pinhole camera. Pixel (i, j) covers [i, i+1) x [j, j+1); its centre is (i + 0.5, j + 0.5).
struct Camera {
  int width = 0;
  int height = 0;
  double fx = 0, fy = 0, cx = 0, cy = 0;  // pixels
  // Rigid transform from the rig frame to the camera frame (x right, y down, z forward).
  glm::dmat4 rig_to_camera{1.0};

  glm::dvec3 center_rig() const;  // camera centre in the rig frame
  // Unit direction, rig frame, of the ray through continuous pixel coordinates (px, py).
  glm::dvec3 ray_direction_rig(double px, double py) const;
  // Projects a rig-frame point to continuous pixel coordinates; false if behind the camera.
  bool project(const glm::dvec3& p_rig, glm::dvec2* pixel) const;
  // Pinhole camera of the given size and vertical field of view at the rig origin.
  static Camera from_fov(int width, int height, double fov_y_deg);
};

enum class DomainKind { kPlanar, kDirectional };
const char* to_string(DomainKind kind);

// How light samples and queries map to the index space (DESIGN.md "LightDomain").
//  planar:      lights are positions on a plane; index space = in-plane coordinates (u, v).
//  directional: lights are unit directions from the object centre (RTI domes, far field);
//               index space = the unit vector itself (chord distance is monotone in angle);
//               triangulation in an azimuthal equidistant projection around `pole`.
struct LightDomain {
  DomainKind kind = DomainKind::kPlanar;
  glm::dvec3 origin{0.0, 0.0, 0.0};  // planar: a point of the light plane
  glm::dvec3 normal{0.0, 0.0, 1.0};  // planar: unit normal, pointing towards the object
  glm::dvec3 u_axis{1.0, 0.0, 0.0};  // planar: in-plane unit axes
  glm::dvec3 v_axis{0.0, 1.0, 0.0};
  // The object's centre, rig frame: the directional domain's centre, and the distance of the
  // proxy plane used by the spot model (a plane parallel to the light plane through it).
  glm::dvec3 object_center{0.0, 0.0, 1.8};
};

struct LightSample {
  int id = 0;
  std::string file;                      // relative to the package root, e.g. "images/0000.exr"
  glm::dvec3 position{0.0};              // planar domain: rig frame, metres
  glm::dvec3 direction{0.0, 0.0, -1.0};  // directional domain: unit vector from object to light
  glm::dvec3 intensity{1.0};             // RGB intensity the image was captured with
  double exposure = 1.0;                 // relative exposure of the photograph
  uint64_t bytes = 0;                    // file size
  std::string sha256;                    // lowercase hex
};

// A tracked flashlight. Without a cone it is an omnidirectional point light at `position`,
// and `direction` only selects the images (as in the paper).
struct VirtualLight {
  glm::dvec3 position{0.0};
  glm::dvec3 direction{0.0, 0.0, 1.0};
  std::optional<double> cone_half_angle_deg;  // (0, 90); none = omnidirectional
  // Fraction of the cone's half-angle over which the edge fades to zero (0 = hard edge).
  double falloff = 0.2;
  glm::dvec3 intensity{1.0};  // RGB scale relative to the captured lights
};

struct Weight {
  int sample = -1;
  double weight = 0.0;
};

// What a selector returns: a list of (sample index, weight) summing to 1, up to kMaxWeights
// (kernel weighs every light, signed). Fixed capacity so that the per-frame path never allocates.
struct Weights {
  std::array<Weight, kMaxWeights> items{};
  int count = 0;
  bool fell_back = false;  // the method fell back to knn (degenerate triangulation)

  void clear() {
    count = 0;
    fell_back = false;
  }
  void add(int sample, double weight) {
    if (count < kMaxWeights) items[count++] = {sample, weight};
  }
  double sum() const {
    double s = 0;
    for (int i = 0; i < count; ++i) s += items[i].weight;
    return s;
  }
  void normalize();  // scale to sum 1; drops non-positive weights
  const Weight* begin() const { return items.data(); }
  const Weight* end() const { return items.data() + count; }
};

}  // namespace vlight::lightfield
