#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>

#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/detail/eq1.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/nearfield.h"

namespace vlight::lightfield {

int nearfield_lattice_px(int image_width) {
  const int t = int(std::lround(image_width / 30.0 / 8.0)) * 8;
  return std::clamp(t, 16, 64);
}

NearfieldSelector::NearfieldSelector(const LightGrid& grid, const Interpolant& base,
                                     const Camera& camera)
    : grid_(&grid), base_(&base), camera_(camera), lattice_px_(nearfield_lattice_px(camera.width)) {
  nx_ = std::max(1, (camera.width + lattice_px_ - 1) / lattice_px_);
  ny_ = std::max(1, (camera.height + lattice_px_ - 1) / lattice_px_);
}

void NearfieldSelector::prepare(const VirtualLight& light, const LightQuery& global,
                                const std::vector<glm::dvec3>& sample_scale) {
  const int nodes_x = nx_ + 1, nodes_y = ny_ + 1;
  nodes_.resize(size_t(nodes_x) * nodes_y);
  cells_.resize(size_t(nx_) * ny_);
  used_.clear();
  if (!global.lit) {
    for (Cell& c : cells_) c.count = 0;
    return;
  }
  const LightDomain& d = grid_->domain();
  const glm::dvec3 C = camera_.center_rig(), P = light.position, n = d.normal;
  const double plane_d = glm::dot(n, d.object_center);  // proxy plane: n.x = plane_d
  Weights fallback;
  base_->weights(global, &fallback);
  tbb::parallel_for(0, nodes_y, [&](int j) {
    Weights w;
    for (int i = 0; i < nodes_x; ++i) {
      Node& node = nodes_[size_t(j) * nodes_x + i];
      const glm::dvec3 ray =
          camera_.ray_direction_rig(i * lattice_px_ + 0.5, j * lattice_px_ + 0.5);
      const double denom = glm::dot(n, ray);
      double s = denom != 0 ? (plane_d - glm::dot(n, C)) / denom : -1;
      if (depth_) {
        // The surface point the node's pixel sees, where the depth map has one.
        const int px = std::min(i * lattice_px_, camera_.width - 1),
                  py = std::min(j * lattice_px_, camera_.height - 1);
        const float dd = half_to_float(depth_->pixels[(size_t(py) * camera_.width + px) * 3]);
        if (dd > 0 && std::isfinite(dd)) s = dd;
      }
      const Weights* use = &fallback;
      double ratio = 1.0;
      if (s > 0 && std::isfinite(s)) {
        const glm::dvec3 X = C + s * ray;
        // The flashlight must be in front of the surface point (on the light plane's side): a
        // light past it lights its back, which no captured light did. Such a node gets none.
        if (!(glm::dot(n, P - X) < -1e-9)) {
          node.count = 0;
          continue;
        }
        // The line from X through P, queried from a point strictly between them (X itself lies
        // on the proxy plane, where the "behind the object" test is on its edge).
        VirtualLight line;
        line.position = 0.5 * (X + P);
        line.direction = P - X;
        const LightQuery q = grid_->query(line);
        if (q.lit) {
          base_->weights(q, &w);
          use = &w;
          // The captured light actually used: the hull-clamped point on the light plane.
          const glm::dvec3 Q = d.origin + q.index_point.x * d.u_axis + q.index_point.y * d.v_axis;
          const double pd = glm::dot(P - X, P - X);
          ratio = pd > 1e-12 ? std::clamp(glm::dot(Q - X, Q - X) / pd, 0.0, 1e4) : 1.0;
        }
      }
      node.count = 0;
      for (const Weight& x : *use)
        if (node.count < 8) {
          node.sample[node.count] = x.sample;
          node.w[node.count++] = x.weight * ratio;
        }
    }
  });
  // Cells: the union of their corners' lights, with each light's weight at the four corners.
  tbb::parallel_for(0, ny_, [&](int cy) {
    for (int cx = 0; cx < nx_; ++cx) {
      Cell& cell = cells_[size_t(cy) * nx_ + cx];
      cell.count = 0;
      const Node* corner[4] = {
          &nodes_[size_t(cy) * nodes_x + cx], &nodes_[size_t(cy) * nodes_x + cx + 1],
          &nodes_[size_t(cy + 1) * nodes_x + cx], &nodes_[size_t(cy + 1) * nodes_x + cx + 1]};
      for (int k = 0; k < 4; ++k)
        for (int e = 0; e < corner[k]->count; ++e) {
          const int smp = corner[k]->sample[e];
          int u = 0;
          while (u < cell.count && cell.sample[u] != smp) ++u;
          if (u == cell.count) {
            if (cell.count == kMaxNearfieldCellInputs) continue;
            cell.sample[u] = smp;
            for (int c = 0; c < 3; ++c) cell.scale[u][c] = float(sample_scale[smp][c]);
            for (float& v : cell.w[u]) v = 0.0f;
            ++cell.count;
          }
          cell.w[u][k] = float(corner[k]->w[e]);
        }
    }
  });
  // The lights used: every node's (the cells' unions are made of them).
  seen_.assign(size_t(grid_->size()), 0);
  for (const Node& node : nodes_)
    for (int e = 0; e < node.count; ++e)
      if (!seen_[node.sample[e]]) {
        seen_[node.sample[e]] = 1;
        used_.push_back(node.sample[e]);
      }
}

namespace {

// out[e] = sum_u (wl_u + (wr_u - wl_u) * fx(e)) * scale_u[e % 3] * image_u[e] over one cell's
// row segment of `pixels` pixels, fx = pixel offset / lattice spacing.
void blend_segment_portable(int count, const float* wl, const float* wr, const float (*scale)[3],
                            const uint16_t* const* src, int pixels, float inv_t, float* out) {
  for (int x = 0; x < pixels; ++x) {
    const float fx = float(x) * inv_t;
    float acc[3] = {0, 0, 0};
    for (int u = 0; u < count; ++u) {
      const float w = wl[u] + (wr[u] - wl[u]) * fx;
      for (int c = 0; c < 3; ++c) acc[c] += w * scale[u][c] * half_to_float(src[u][x * 3 + c]);
    }
    for (int c = 0; c < 3; ++c) out[x * 3 + c] = acc[c];
  }
}

#if VLIGHT_X86_SIMD
// With `eq1` (its layers at this segment's first pixel), Eq. 1 is applied to each 8 pixels
// before they leave the registers.
__attribute__((target("avx2,fma,f16c"))) void blend_segment_avx2(
    int count, const float* wl, const float* wr, const float (*scale)[3],
    const uint16_t* const* src, int pixels, float inv_t, float* out, const Eq1Layers* eq1) {
  const detail::Eq1Avx2 e(eq1 ? eq1->t : 0.0f);
  const int full = pixels / 8 * 8;  // 8 pixels = 24 values = three vectors
  // fx per value: value e belongs to pixel e / 3.
  alignas(32) static const float fxe[24] = {0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3,
                                            4, 4, 4, 5, 5, 5, 6, 6, 6, 7, 7, 7};
  if (full > 0) {
    // The weights are linear along the row: per image, three vectors of weight x channel scale
    // for the first 8 pixels, advanced by a constant step every 8 pixels.
    __m256 ws[kMaxNearfieldCellInputs][3], step[kMaxNearfieldCellInputs][3];
    const __m256 inv = _mm256_set1_ps(inv_t);
    for (int u = 0; u < count; ++u) {
      const float* s = scale[u];
      const __m256 sc[3] = {_mm256_setr_ps(s[0], s[1], s[2], s[0], s[1], s[2], s[0], s[1]),
                            _mm256_setr_ps(s[2], s[0], s[1], s[2], s[0], s[1], s[2], s[0]),
                            _mm256_setr_ps(s[1], s[2], s[0], s[1], s[2], s[0], s[1], s[2])};
      const __m256 base = _mm256_set1_ps(wl[u]), slope = _mm256_set1_ps(wr[u] - wl[u]);
      const __m256 advance = _mm256_set1_ps(8.0f * (wr[u] - wl[u]) * inv_t);
      for (int k = 0; k < 3; ++k) {
        const __m256 fx = _mm256_mul_ps(_mm256_load_ps(fxe + 8 * k), inv);
        ws[u][k] = _mm256_mul_ps(_mm256_fmadd_ps(slope, fx, base), sc[k]);
        step[u][k] = _mm256_mul_ps(advance, sc[k]);
      }
    }
    for (int x0 = 0; x0 < full; x0 += 8) {
      __m256 acc[3] = {_mm256_setzero_ps(), _mm256_setzero_ps(), _mm256_setzero_ps()};
      for (int u = 0; u < count; ++u) {
        const uint16_t* p = src[u] + size_t(x0) * 3;
        for (int k = 0; k < 3; ++k) {
          const __m256 v =
              _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(p + 8 * k)));
          acc[k] = _mm256_fmadd_ps(ws[u][k], v, acc[k]);
          ws[u][k] = _mm256_add_ps(ws[u][k], step[u][k]);
        }
      }
      if (eq1) {
        e.store8(acc[0], acc[1], acc[2], eq1->M, eq1->K, eq1->A, size_t(x0), out + size_t(x0) * 3);
        continue;
      }
      for (int k = 0; k < 3; ++k) _mm256_storeu_ps(out + size_t(x0) * 3 + 8 * k, acc[k]);
    }
  }
  if (full < pixels) {
    const uint16_t* rest[kMaxNearfieldCellInputs];
    float wl2[kMaxNearfieldCellInputs], wr2[kMaxNearfieldCellInputs];
    for (int u = 0; u < count; ++u) {
      rest[u] = src[u] + size_t(full) * 3;
      // Weights re-based at the tail's first pixel.
      const float a = float(full) * inv_t;
      wl2[u] = wl[u] + (wr[u] - wl[u]) * a;
      wr2[u] = wl2[u] + (wr[u] - wl[u]);  // same slope per lattice spacing
    }
    blend_segment_portable(count, wl2, wr2, scale, rest, pixels - full, inv_t,
                           out + size_t(full) * 3);
    if (eq1)
      detail::composite_portable(out, eq1->M, eq1->K, eq1->A, eq1->t, size_t(full), size_t(pixels),
                                 out);
  }
}
#endif

}  // namespace

void NearfieldSelector::blend_rows(int y_begin, int y_end,
                                   const std::vector<const uint16_t*>& images, float* out,
                                   const Eq1Layers* eq1) const {
  const int W = camera_.width, T = lattice_px_;
  const float inv_t = 1.0f / float(T);
  const bool avx2 = detail::have_avx2_fma_f16c();
  for (int y = y_begin; y < y_end; ++y) {
    const int cy = std::min(y / T, ny_ - 1);
    const float fy = float(y - cy * T) / T;
    for (int cx = 0; cx < nx_; ++cx) {
      const Cell& cell = cells_[size_t(cy) * nx_ + cx];
      const int x0 = cx * T, pixels = std::min(T, W - x0);
      float* dst = out + (size_t(y) * W + x0) * 3;
      // Eq. 1's layers at this segment's first pixel.
      Eq1Layers seg;
      if (eq1) {
        const size_t p = size_t(y - y_begin) * W + x0;
        seg = {eq1->M ? eq1->M + p : nullptr, eq1->K ? eq1->K + p : nullptr,
               eq1->A ? eq1->A + 3 * p : nullptr, eq1->t};
      }
      if (cell.count == 0) {
        std::fill(dst, dst + size_t(pixels) * 3, 0.0f);
        if (eq1) composite_span(dst, seg.M, seg.K, seg.A, seg.t, size_t(pixels), dst);
        continue;
      }
      float wl[kMaxNearfieldCellInputs], wr[kMaxNearfieldCellInputs];
      const uint16_t* src[kMaxNearfieldCellInputs];
      for (int u = 0; u < cell.count; ++u) {
        wl[u] = cell.w[u][0] + (cell.w[u][2] - cell.w[u][0]) * fy;
        wr[u] = cell.w[u][1] + (cell.w[u][3] - cell.w[u][1]) * fy;
        src[u] = images[cell.sample[u]] + (size_t(y) * W + x0) * 3;
      }
#if VLIGHT_X86_SIMD
      if (avx2) {
        blend_segment_avx2(cell.count, wl, wr, cell.scale, src, pixels, inv_t, dst,
                           eq1 ? &seg : nullptr);
        continue;
      }
#endif
      blend_segment_portable(cell.count, wl, wr, cell.scale, src, pixels, inv_t, dst);
      if (eq1) composite_span(dst, seg.M, seg.K, seg.A, seg.t, size_t(pixels), dst);
    }
  }
}

std::vector<std::pair<int, double>> NearfieldSelector::weights_at(int x, int y) const {
  std::vector<std::pair<int, double>> r;
  if (cells_.empty()) return r;
  const int T = lattice_px_;
  const int cx = std::min(x / T, nx_ - 1), cy = std::min(y / T, ny_ - 1);
  const double fx = double(x - cx * T) / T, fy = double(y - cy * T) / T;
  const Cell& cell = cells_[size_t(cy) * nx_ + cx];
  for (int u = 0; u < cell.count; ++u) {
    const double l = cell.w[u][0] + (cell.w[u][2] - cell.w[u][0]) * fy;
    const double rr = cell.w[u][1] + (cell.w[u][3] - cell.w[u][1]) * fy;
    r.push_back({cell.sample[u], (l + (rr - l) * fx) * cell.scale[u][0]});
  }
  return r;
}

}  // namespace vlight::lightfield
