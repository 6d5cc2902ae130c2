#include "vlight/lightfield/spot.h"

#include <algorithm>
#include <cmath>

namespace vlight::lightfield {

SpotProfile SpotProfile::from(const VirtualLight& light) {
  SpotProfile p;
  p.position = light.position;
  double len = glm::length(light.direction);
  p.omni = !light.cone_half_angle_deg.has_value();
  if (!p.omni) {
    p.axis = len > 0 ? light.direction / len : glm::dvec3(0, 0, 1);
    double outer = std::clamp(*light.cone_half_angle_deg, 0.0, 180.0) * M_PI / 180.0;
    double inner = outer * (1.0 - std::clamp(light.falloff, 0.0, 1.0));
    p.cos_outer = std::cos(outer);
    p.cos_inner = std::cos(inner);
  }
  return p;
}

double SpotProfile::value_from_cos(double c) const {
  if (omni) return 1.0;
  if (c <= cos_outer) return 0.0;
  if (c >= cos_inner) return 1.0;
  double x = (c - cos_outer) / (cos_inner - cos_outer);
  return x * x * (3.0 - 2.0 * x);  // smoothstep
}

double spot_factor(const VirtualLight& light, const glm::dvec3& point) {
  SpotProfile p = SpotProfile::from(light);
  if (p.omni) return 1.0;
  glm::dvec3 v = point - p.position;
  double len = glm::length(v);
  if (!(len > 0)) return 0.0;
  return p.value_from_cos(glm::dot(v, p.axis) / len);
}

void spot_mask(const Camera& camera, const LightDomain& domain, const VirtualLight& light,
               float* mask) {
  spot_mask_rows(camera, domain, light, 0, camera.height, mask);
}

void spot_mask_rows(const Camera& camera, const LightDomain& domain, const VirtualLight& light,
                    int y_begin, int y_end, float* mask) {
  const size_t n = size_t(camera.width) * (y_end - y_begin);
  SpotProfile p = SpotProfile::from(light);
  if (p.omni) {
    std::fill(mask, mask + n, 1.0f);
    return;
  }
  // Proxy plane: normal = the light plane's normal, through the object centre.
  const glm::dvec3 nrm = glm::normalize(domain.normal);
  const double plane_d = glm::dot(nrm, domain.object_center);
  const glm::dvec3 o = camera.center_rig();
  const glm::dmat3 cam_to_rig = glm::transpose(glm::dmat3(camera.rig_to_camera));
  // Unnormalised ray direction is affine in (px, py): d = d0 + px * dx + py * dy.
  const glm::dvec3 dx = cam_to_rig * glm::dvec3(1.0 / camera.fx, 0, 0);
  const glm::dvec3 dy = cam_to_rig * glm::dvec3(0, 1.0 / camera.fy, 0);
  const glm::dvec3 d0 =
      cam_to_rig * glm::dvec3(-camera.cx / camera.fx, -camera.cy / camera.fy, 1.0);
  const double od = plane_d - glm::dot(nrm, o);
  const glm::dvec3 op = o - p.position;  // X - P = (o - P) + s * d
  const float cos_outer = float(p.cos_outer), cos_inner = float(p.cos_inner);
  const float inv_band = cos_inner > cos_outer ? 1.0f / (cos_inner - cos_outer) : 1e30f;
  const glm::vec3 axis(p.axis);
  for (int y = y_begin; y < y_end; ++y) {
    const glm::dvec3 row_d = d0 + (y + 0.5) * dy;
    float* out = mask + size_t(y - y_begin) * camera.width;
    // Per-row float math so the loop vectorises.
    const glm::vec3 rd(row_d + 0.5 * dx), ddx(dx), fop(op);
    const float nrd = float(glm::dot(nrm, row_d + 0.5 * dx)), ndx = float(glm::dot(nrm, dx));
    const float fod = float(od);
    for (int x = 0; x < camera.width; ++x) {
      const float fx = float(x);
      const float dxv = rd.x + fx * ddx.x, dyv = rd.y + fx * ddx.y, dzv = rd.z + fx * ddx.z;
      const float denom = nrd + fx * ndx;
      const float s = denom > 1e-12f ? fod / denom : -1.0f;
      const float vx = fop.x + s * dxv, vy = fop.y + s * dyv, vz = fop.z + s * dzv;
      const float len2 = vx * vx + vy * vy + vz * vz;
      const float c = (vx * axis.x + vy * axis.y + vz * axis.z) / std::sqrt(std::max(len2, 1e-30f));
      float t = std::clamp((c - cos_outer) * inv_band, 0.0f, 1.0f);
      float k = t * t * (3.0f - 2.0f * t);
      out[x] = s > 0.0f ? k : 0.0f;
    }
  }
}

double footprint_radius_m(const LightDomain& domain, const VirtualLight& light) {
  if (!light.cone_half_angle_deg) return INFINITY;
  const glm::dvec3 nrm = glm::normalize(domain.normal);
  double dist = std::abs(glm::dot(nrm, domain.object_center - light.position));
  return dist * std::tan(*light.cone_half_angle_deg * M_PI / 180.0);
}

}  // namespace vlight::lightfield
