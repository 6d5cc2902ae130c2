#include "vlight/modes/producers.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "vlight/lightfield/shadow.h"
#include "vlight/lightfield/spot.h"

namespace vlight::modes {
namespace lf = vlight::lightfield;

Status WorldFrame::prepare(const lf::VirtualLight& light, lf::FrameInfo* info) {
  const lf::Camera& c = world_.viewpoint();
  light_ = light;
  lf::FrameLayout& L = info->layout;
  L.width = c.width;
  L.height = c.height;
  L.M = Ml_ != nullptr;
  L.K = true;  // 0 where no world point
  L.A = world_.ambient().pixels.data();
  return {};
}

void WorldFrame::fill_masks(int y0, int y1, float* M, float* K) const {
  const lf::WorldPoints& pts = world_.points();
  const size_t p0 = size_t(y0) * pts.width, p1 = size_t(y1) * pts.width;
  if (M) lf::project_shadow_span(*Ml_, pts, p0, p1, M);
  if (K && frustum_)
    lf::frustum_mask_points_span(*frustum_, pts, p0, p1, K);
  else if (K)
    lf::spot_mask_points_span(light_, pts, p0, p1, K);
}

void WorldFrame::fill_rows(int y0, int y1, float* S) const { world_.shade_rows(light_, y0, y1, S); }

Status ProjectorFrame::prepare(const lf::VirtualLight& light, lf::FrameInfo* info) {
  const lf::Camera& c = projector_.camera;
  const int w = c.width, h = c.height;
  light_ = light;
  object_.depth(c, pose_, &depth_);
  lit_.resize(size_t(w) * h);
  for (size_t i = 0; i < lit_.size(); ++i) lit_[i] = std::isfinite(depth_[i]) ? 0.0f : 1.0f;
  // Soft edge: two box passes (a tent of half-width soft_edge_px) over the silhouette.
  const int r = std::clamp(int(std::lround(0.5 * soft_edge_px_)), 0, 256);
  if (r > 0) {
    blur_.resize(lit_.size());
    // Each pass's rows depend only on the other buffer: row-parallel.
    for (int pass = 0; pass < 2; ++pass) {
      tbb::parallel_for(0, h, [&](int y) {
        for (int x = 0; x < w; ++x) {
          double s = 0;
          for (int k = -r; k <= r; ++k) s += lit_[size_t(y) * w + std::clamp(x + k, 0, w - 1)];
          blur_[size_t(y) * w + x] = float(s / (2 * r + 1));
        }
      });
      tbb::parallel_for(0, h, [&](int y) {
        for (int x = 0; x < w; ++x) {
          double s = 0;
          for (int k = -r; k <= r; ++k) s += blur_[size_t(std::clamp(y + k, 0, h - 1)) * w + x];
          lit_[size_t(y) * w + x] = float(s / (2 * r + 1));
        }
      });
    }
  }
  lf::FrameLayout& L = info->layout;
  L.width = w;
  L.height = h;
  L.M = true;
  L.K = true;
  return {};
}

void ProjectorFrame::fill_masks(int y0, int y1, float* M, float* K) const {
  const lf::Camera& c = projector_.camera;
  const size_t p0 = size_t(y0) * c.width, p1 = size_t(y1) * c.width;
  if (M) std::copy(lit_.begin() + p0, lit_.begin() + p1, M);
  if (!K) return;
  const lf::SpotProfile spot = lf::SpotProfile::from(light_);
  for (int y = y0; y < y1; ++y)
    for (int x = 0; x < c.width; ++x) {
      const glm::dvec3 d = c.ray_direction_rig(x + 0.5, y + 0.5);
      const double k =
          spot.omni ? 1.0 : std::clamp(spot.value_from_cos(glm::dot(spot.axis, d)), 0.0, 1.0);
      K[size_t(y - y0) * c.width + x] = std::isfinite(k) ? float(k) : 0.0f;
    }
}

void ProjectorFrame::fill_rows(int y0, int y1, float* S) const {
  const size_t row = size_t(projector_.camera.width) * 3;
  std::fill(S + y0 * row, S + y1 * row, 1.0f);
}

size_t ProjectorFrame::bytes_held() const {
  return (depth_.capacity() + lit_.capacity() + blur_.capacity()) * sizeof(float);
}

void frame_as_light(const Projector& pr, const lf::Image& frame, lf::ShadowImage* Ml) {
  Ml->camera = pr.camera;
  const size_t n = size_t(pr.camera.width) * pr.camera.height;
  Ml->factor.assign(n, 1.0f);
  Ml->depth.assign(n, 0.0f);
  if (frame.width == pr.camera.width && frame.height == pr.camera.height && frame.channels >= 3)
    for (size_t i = 0; i < n; ++i) {
      const float* px = &frame.pixels[i * frame.channels];
      Ml->factor[i] = std::clamp(0.2126f * px[0] + 0.7152f * px[1] + 0.0722f * px[2], 0.0f, 1.0f);
    }
}

}  // namespace vlight::modes
