#include <cmath>

#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

glm::dvec3 Camera::center_rig() const {
  glm::dmat4 cam_to_rig = glm::inverse(rig_to_camera);
  return glm::dvec3(cam_to_rig * glm::dvec4(0, 0, 0, 1));
}

glm::dvec3 Camera::ray_direction_rig(double px, double py) const {
  glm::dvec3 d_cam((px - cx) / fx, (py - cy) / fy, 1.0);
  // Rotation part only: rig_to_camera's 3x3 is orthonormal, its transpose is the inverse.
  glm::dmat3 r(rig_to_camera);
  return glm::normalize(glm::transpose(r) * d_cam);
}

bool Camera::project(const glm::dvec3& p_rig, glm::dvec2* pixel) const {
  glm::dvec3 p = glm::dvec3(rig_to_camera * glm::dvec4(p_rig, 1.0));
  if (p.z <= 1e-12) return false;
  *pixel = {fx * p.x / p.z + cx, fy * p.y / p.z + cy};
  return true;
}

Camera Camera::from_fov(int width, int height, double fov_y_deg) {
  Camera c;
  c.width = width;
  c.height = height;
  c.fy = 0.5 * height / std::tan(0.5 * fov_y_deg * M_PI / 180.0);
  c.fx = c.fy;
  c.cx = 0.5 * width;
  c.cy = 0.5 * height;
  return c;
}

const char* to_string(DomainKind kind) {
  return kind == DomainKind::kPlanar ? "planar" : "directional";
}

void Weights::normalize() {
  int n = 0;
  double s = 0;
  for (int i = 0; i < count; ++i) {
    if (items[i].weight > 0 && std::isfinite(items[i].weight)) {
      items[n++] = items[i];
      s += items[i].weight;
    }
  }
  count = n;
  if (s <= 0) {
    count = 0;
    return;
  }
  for (int i = 0; i < count; ++i) items[i].weight /= s;
}

}  // namespace vlight::lightfield
