#include "vlight/lightfield/spot.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "vlight/lightfield/detail/cpu_features.h"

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

namespace {

// One row of the spot mask: pixel x's ray is rd + x * ddx (unnormalised, rig frame); it meets
// the proxy plane at s = od / (n.rd + x n.ddx); X - P = op + s * ray.
struct MaskRow {
  glm::vec3 rd, ddx, op, axis;
  float nrd, ndx, od, cos_outer, inv_band;
};

inline float mask_value(const MaskRow& r, float fx) {
  const float dxv = r.rd.x + fx * r.ddx.x, dyv = r.rd.y + fx * r.ddx.y, dzv = r.rd.z + fx * r.ddx.z;
  const float denom = r.nrd + fx * r.ndx;
  if (!(denom > 1e-12f)) return 0.0f;  // the ray misses the proxy plane
  const float s = r.od / denom;
  if (!(s > 0.0f)) return 0.0f;
  const float vx = r.op.x + s * dxv, vy = r.op.y + s * dyv, vz = r.op.z + s * dzv;
  const float len = std::sqrt(std::max(vx * vx + vy * vy + vz * vz, 1e-30f));
  const float c = (vx * r.axis.x + vy * r.axis.y + vz * r.axis.z) / len;
  const float t = std::clamp((c - r.cos_outer) * r.inv_band, 0.0f, 1.0f);
  return t * t * (3.0f - 2.0f * t);  // smoothstep, as SpotProfile::value_from_cos
}

void mask_row_portable(const MaskRow& r, int x0, int width, float* out) {
  for (int x = x0; x < width; ++x) out[x] = mask_value(r, float(x));
}

#if VLIGHT_X86_SIMD
__attribute__((target("avx2,fma"))) void mask_row_avx2(const MaskRow& r, int width, float* out) {
  const __m256 lane = _mm256_setr_ps(0, 1, 2, 3, 4, 5, 6, 7);
  const __m256 rdx = _mm256_set1_ps(r.rd.x), rdy = _mm256_set1_ps(r.rd.y),
               rdz = _mm256_set1_ps(r.rd.z);
  const __m256 ddx = _mm256_set1_ps(r.ddx.x), ddy = _mm256_set1_ps(r.ddx.y),
               ddz = _mm256_set1_ps(r.ddx.z);
  const __m256 opx = _mm256_set1_ps(r.op.x), opy = _mm256_set1_ps(r.op.y),
               opz = _mm256_set1_ps(r.op.z);
  const __m256 ax = _mm256_set1_ps(r.axis.x), ay = _mm256_set1_ps(r.axis.y),
               az = _mm256_set1_ps(r.axis.z);
  const __m256 nrd = _mm256_set1_ps(r.nrd), ndx = _mm256_set1_ps(r.ndx), od = _mm256_set1_ps(r.od);
  const __m256 co = _mm256_set1_ps(r.cos_outer), ib = _mm256_set1_ps(r.inv_band);
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f), three = _mm256_set1_ps(3.0f);
  const __m256 two = _mm256_set1_ps(2.0f), eps = _mm256_set1_ps(1e-12f),
               tiny = _mm256_set1_ps(1e-30f);
  int x = 0;
  for (; x + 8 <= width; x += 8) {
    const __m256 fx = _mm256_add_ps(_mm256_set1_ps(float(x)), lane);
    const __m256 dxv = _mm256_fmadd_ps(fx, ddx, rdx), dyv = _mm256_fmadd_ps(fx, ddy, rdy),
                 dzv = _mm256_fmadd_ps(fx, ddz, rdz);
    const __m256 denom = _mm256_fmadd_ps(fx, ndx, nrd);
    const __m256 s = _mm256_div_ps(od, denom);
    const __m256 valid =
        _mm256_and_ps(_mm256_cmp_ps(denom, eps, _CMP_GT_OQ), _mm256_cmp_ps(s, zero, _CMP_GT_OQ));
    const __m256 vx = _mm256_fmadd_ps(s, dxv, opx), vy = _mm256_fmadd_ps(s, dyv, opy),
                 vz = _mm256_fmadd_ps(s, dzv, opz);
    const __m256 len2 = _mm256_max_ps(
        _mm256_fmadd_ps(vx, vx, _mm256_fmadd_ps(vy, vy, _mm256_mul_ps(vz, vz))), tiny);
    const __m256 dot = _mm256_fmadd_ps(vx, ax, _mm256_fmadd_ps(vy, ay, _mm256_mul_ps(vz, az)));
    const __m256 c = _mm256_div_ps(dot, _mm256_sqrt_ps(len2));
    __m256 t = _mm256_mul_ps(_mm256_sub_ps(c, co), ib);
    t = _mm256_min_ps(_mm256_max_ps(t, zero), one);
    const __m256 k = _mm256_mul_ps(_mm256_mul_ps(t, t), _mm256_fnmadd_ps(two, t, three));
    _mm256_storeu_ps(out + x, _mm256_and_ps(k, valid));
  }
  mask_row_portable(r, x, width, out);
}
#endif

[[maybe_unused]] bool have_avx2_fma() { return detail::have_avx2_fma_f16c(); }

}  // namespace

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
  for (int y = y_begin; y < y_end; ++y) {
    const glm::dvec3 rd = d0 + (y + 0.5) * dy + 0.5 * dx;  // ray of pixel (0, y)'s centre
    MaskRow row;
    row.rd = glm::vec3(rd);
    row.ddx = glm::vec3(dx);
    row.op = glm::vec3(op);
    row.axis = glm::vec3(p.axis);
    row.nrd = float(glm::dot(nrm, rd));
    row.ndx = float(glm::dot(nrm, dx));
    row.od = float(od);
    row.cos_outer = cos_outer;
    row.inv_band = inv_band;
    float* out = mask + size_t(y - y_begin) * camera.width;
#if VLIGHT_X86_SIMD
    if (have_avx2_fma()) {
      mask_row_avx2(row, camera.width, out);
      continue;
    }
#endif
    mask_row_portable(row, 0, camera.width, out);
  }
}

double footprint_radius_m(const LightDomain& domain, const VirtualLight& light) {
  if (!light.cone_half_angle_deg) return INFINITY;
  const glm::dvec3 nrm = glm::normalize(domain.normal);
  double dist = std::abs(glm::dot(nrm, domain.object_center - light.position));
  return dist * std::tan(*light.cone_half_angle_deg * M_PI / 180.0);
}

}  // namespace vlight::lightfield
