#include "vlight/lightfield/shadow.h"

#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>

#include <algorithm>
#include <cmath>
#include <limits>

#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/spot.h"

namespace vlight::lightfield {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

float luma(const float* rgb) { return 0.2126f * rgb[0] + 0.7152f * rgb[1] + 0.0722f * rgb[2]; }

}  // namespace

ShadowImage ShadowImage::lit(const Camera& camera) {
  ShadowImage s;
  s.camera = camera;
  const size_t n = size_t(camera.width) * camera.height;
  s.factor.assign(n, 1.0f);
  s.depth.assign(n, kInf);
  return s;
}

ShadowImage ShadowImage::from_depth(const Camera& camera, const std::vector<float>& depth,
                                    float m0) {
  ShadowImage s = lit(camera);
  for (size_t i = 0; i < s.depth.size() && i < depth.size(); ++i)
    if (std::isfinite(depth[i]) && depth[i] >= 0) {
      s.depth[i] = depth[i];
      s.factor[i] = m0;
    }
  return s;
}

void ShadowImage::join(const ShadowImage& o) {
  if (o.factor.size() != factor.size() || o.depth.size() != depth.size()) return;
  for (size_t i = 0; i < factor.size(); ++i) {
    if (o.factor[i] < factor[i]) factor[i] = o.factor[i];
    if (o.depth[i] < depth[i]) depth[i] = o.depth[i];
  }
}

Camera light_camera(const VirtualLight& light, int size) {
  size = std::max(size, 1);
  const double half_deg =
      light.cone_half_angle_deg ? std::clamp(*light.cone_half_angle_deg, 0.5, 89.0) : 60.0;
  Camera c;
  c.width = c.height = size;
  c.fx = c.fy = 0.5 * size / std::tan(half_deg * M_PI / 180.0);
  c.cx = c.cy = 0.5 * size;
  glm::dvec3 z = light.direction;
  if (!(glm::length(z) > 0) || !std::isfinite(glm::length(z))) z = {0, 0, 1};
  z = glm::normalize(z);
  glm::dvec3 x = glm::cross(glm::dvec3(0, 1, 0), z);  // image x along the rig's x where it can
  if (glm::length(x) < 1e-9) x = glm::cross(glm::dvec3(0, 0, -1), z);
  x = glm::normalize(x);
  const glm::dvec3 y = glm::cross(z, x);
  const glm::dvec3 axes[3] = {x, y, z};
  glm::dmat4 m(1.0);
  for (int r = 0; r < 3; ++r) {
    for (int col = 0; col < 3; ++col) m[col][r] = axes[r][col];
    m[3][r] = -glm::dot(axes[r], light.position);
  }
  c.rig_to_camera = m;
  return c;
}

void project_shadow_span(const ShadowImage& Ml, const WorldPoints& view, size_t p0, size_t p1,
                         float* M) {
  const Camera& c = Ml.camera;
  const int lw = c.width, lh = c.height;
  const glm::dvec3 centre = c.center_rig();
  const bool usable = lw > 0 && lh > 0 && Ml.factor.size() == size_t(lw) * lh &&
                      Ml.depth.size() == Ml.factor.size();
  for (size_t p = p0; p < p1; ++p) {
    float& out = M[p - p0];
    out = 1.0f;
    if (!usable || !view.valid[p]) continue;
    const glm::dvec3 X(view.position[p]);
    const glm::dvec4 q = c.rig_to_camera * glm::dvec4(X, 1.0);
    if (!(q.z > 1e-9)) continue;  // behind the light
    const double u = c.fx * q.x / q.z + c.cx - 0.5, v = c.fy * q.y / q.z + c.cy - 0.5;
    if (!(u > -0.5 && u < lw - 0.5 && v > -0.5 && v < lh - 0.5)) continue;  // outside its image
    const float dist = float(glm::length(X - centre));
    const float limit = dist * 0.995f - 0.001f;  // occluders nearer than this shadow X
    const int x0 = int(std::floor(u)), y0 = int(std::floor(v));
    const double fu = u - x0, fv = v - y0;
    double m = 0.0;
    for (int k = 0; k < 4; ++k) {
      const int x = std::clamp(x0 + (k & 1), 0, lw - 1), y = std::clamp(y0 + (k >> 1), 0, lh - 1);
      const size_t i = size_t(y) * lw + x;
      const double f = Ml.depth[i] < limit ? Ml.factor[i] : 1.0f;
      m += f * ((k & 1) ? fu : 1 - fu) * ((k >> 1) ? fv : 1 - fv);
    }
    out = std::isfinite(m) ? float(std::clamp(m, 0.0, 1.0)) : 1.0f;
  }
}

void project_shadow(const ShadowImage& Ml, const WorldPoints& view, float* M) {
  const size_t n = size_t(view.width) * view.height;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](auto r) {
    project_shadow_span(Ml, view, r.begin(), r.end(), M + r.begin());
  });
}

void spot_mask_points_span(const VirtualLight& light, const WorldPoints& view, size_t p0, size_t p1,
                           float* K) {
  const SpotProfile spot = SpotProfile::from(light);
  for (size_t p = p0; p < p1; ++p) {
    float& out = K[p - p0];
    if (!view.valid[p]) {
      out = 0.0f;
    } else if (spot.omni) {
      out = 1.0f;
    } else {
      const glm::dvec3 d = glm::dvec3(view.position[p]) - spot.position;
      const double len = glm::length(d);
      const double k = len > 0 ? spot.value_from_cos(glm::dot(spot.axis, d / len)) : 0.0;
      out = std::isfinite(k) ? float(std::clamp(k, 0.0, 1.0)) : 0.0f;
    }
  }
}

void spot_mask_points(const VirtualLight& light, const WorldPoints& view, float* K) {
  const size_t n = size_t(view.width) * view.height;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](auto r) {
    spot_mask_points_span(light, view, r.begin(), r.end(), K + r.begin());
  });
}

void frustum_mask_points_span(const Camera& camera, const WorldPoints& view, size_t p0, size_t p1,
                              float* K) {
  for (size_t p = p0; p < p1; ++p) {
    glm::dvec2 uv;
    const bool in = view.valid[p] && camera.project(glm::dvec3(view.position[p]), &uv) &&
                    uv.x >= 0 && uv.y >= 0 && uv.x < camera.width && uv.y < camera.height;
    K[p - p0] = in ? 1.0f : 0.0f;
  }
}

ShadowImage shadow_from_frame(const Camera& camera, const Image& frame, float t1, float t2,
                              float m0) {
  ShadowImage s = ShadowImage::lit(camera);
  if (frame.width != camera.width || frame.height != camera.height || frame.channels < 3) return s;
  const size_t n = s.factor.size();
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 4096), [&](auto r) {
    for (size_t i = r.begin(); i < r.end(); ++i) {
      const float f = shadow_factor(luma(&frame.pixels[i * frame.channels]), t1, t2, m0);
      s.factor[i] = f;
      if (f < 1.0f) s.depth[i] = 0.0f;  // the filmed object stands in front of everything
    }
  });
  return s;
}

double dark_fraction(const Image& frame, float t1) {
  const size_t n = size_t(frame.width) * frame.height;
  if (n == 0 || frame.channels < 3) return 0.0;
  size_t dark = 0;
  for (size_t i = 0; i < n; ++i) {
    const float l = luma(&frame.pixels[i * frame.channels]);
    dark += !(l >= t1);
  }
  return double(dark) / double(n);
}

}  // namespace vlight::lightfield
