// depth-shadows: delaunay's three images, each pixel blending only those whose shadow there
// agrees with the query's, the shadows cast from the package's depth map (issue 13, "shadow
// boundaries re-projected from the depth instead of estimated by flow"):
//   S(x) = sum_i w_i m_i(x) s_i I_i(x) / sum_i w_i m_i(x),   m_i(x) = [V_i(x) = V_Q(x)],
// V_L(x) whether the surface point the pixel sees (the depth map) is lit by light L: a
// screen-space march from it towards L through the depth map, occluded where the map holds a
// surface in front of the marched point; unjudged (agreeing with anything) where the surface
// faces away from L. A disagreeing photograph is still blended where it does not show the
// shadow the map gives it. Where none of the three agrees (a shadow none of them has), the
// next nearest lights that agree are blended; where none of those does, the pixel is
// delaunay's. Exact at captured lights (one image). V is taken on a lattice of at most
// kVisibilityPixels pixels and read at the nearest lattice pixel; each captured light's is made
// once, when a frame first blends it, and kept (a lattice's bytes a light: prepare() allocates
// then, and that frame takes a march longer per light).
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

// The lattice of visibility: every pixel up to about 512 x 384 pixels, else every step-th.
constexpr int kVisibilityPixels = 512 * 384;
constexpr int kMaxSteps = 160;  // march steps per lattice pixel
// The first step: occluders nearer than about 8 lattice pixels are left out (a surface's own
// relief; its shading already shows in the photographs).
constexpr int kFirstStep = 8;
// A photograph shows a shadow the map casts where it is under 0.7 of the agreeing ones.
constexpr float kShadowRatio = 0.7f;
// A light more than about 72 degrees from the surface normal lights it at grazing incidence
// or not at all: an attached shadow, left to the photographs' shading.
constexpr double kGrazing = 0.3;

// Visibility states of a lattice pixel for a light.
constexpr uint8_t kShadowed = 0, kLit = 1, kUnjudged = 2;

class DepthShadows final : public FrameProducer {
 public:
  DepthShadows(const MethodContext& c, std::unique_ptr<Interpolant> delaunay,
               const HalfImage& depth)
      : source_(c), interpolant_(std::move(delaunay)), grid_(c.grid), stand_ins_(c.stand_ins) {
    const Camera& cam = source_.camera();
    width_ = cam.width, height_ = cam.height;
    step_ = std::max(
        1, int(std::ceil(std::sqrt(double(width_) * height_ / double(kVisibilityPixels)))));
    vis_w_ = (width_ + step_ - 1) / step_, vis_h_ = (height_ + step_ - 1) / step_;
    directional_ = grid_.domain().kind == DomainKind::kDirectional;
    rotation_ = glm::dmat3(cam.rig_to_camera);
    translation_ = glm::dvec3(cam.rig_to_camera[3]);
    // The map as floats (0: none), its nearest surface, and the surface point each lattice
    // pixel sees (its centre pixel's; camera frame) with the size of a pixel there.
    depth_.resize(size_t(width_) * height_);
    for (size_t p = 0; p < depth_.size(); ++p) {
      const float d = half_to_float(depth.pixels[p * 3]);
      depth_[p] = std::isfinite(d) && d > 0 ? d : 0.0f;
      if (depth_[p] > 0) nearest_ = std::min(nearest_, double(depth_[p]));
    }
    points_.resize(size_t(vis_w_) * vis_h_);
    normals_.resize(points_.size());
    footprint_.resize(points_.size());
    for (int j = 0; j < vis_h_; ++j)
      for (int i = 0; i < vis_w_; ++i) {
        const int px = std::min(i * step_ + step_ / 2, width_ - 1),
                  py = std::min(j * step_ + step_ / 2, height_ - 1);
        const double d = depth_[size_t(py) * width_ + px];
        const glm::dvec3 ray = glm::normalize(
            glm::dvec3((px + 0.5 - cam.cx) / cam.fx, (py + 0.5 - cam.cy) / cam.fy, 1.0));
        const size_t k = size_t(j) * vis_w_ + i;
        footprint_[k] = float(d / cam.fx);  // a pixel's width there, near the axis
        points_[k] = d * ray;
        // The surface's normal there (towards the camera), from the neighbours' points: where
        // it faces away from a light, the surface shades itself (an attached shadow, smooth in
        // the photographs), which the map's visibility does not judge.
        auto point = [&](int x, int y) {  // none beyond the image
          if (x < 0 || y < 0 || x >= width_ || y >= height_) return std::optional<glm::dvec3>();
          const double e = depth_[size_t(y) * width_ + x];
          return e > 0 ? std::optional<glm::dvec3>(
                             e * glm::normalize(glm::dvec3((x + 0.5 - cam.cx) / cam.fx,
                                                           (y + 0.5 - cam.cy) / cam.fy, 1.0)))
                       : std::nullopt;
        };
        // One-sided differences over a lattice pixel (at least one pixel: the half-float map's
        // steps are about a millimetre), each towards the neighbour nearer in depth: across a depth
        // edge the other side is another surface.
        const int h = step_;
        const auto c0 = point(px, py), l = point(px - h, py), r = point(px + h, py),
                   u = point(px, py - h), w = point(px, py + h);
        auto side = [&](const std::optional<glm::dvec3>& a, const std::optional<glm::dvec3>& b) {
          if (!a && !b) return std::optional<glm::dvec3>();
          if (!a) return std::optional<glm::dvec3>(*b - *c0);
          if (!b) return std::optional<glm::dvec3>(*c0 - *a);
          return std::optional<glm::dvec3>(
              glm::length(*b - *c0) < glm::length(*c0 - *a) ? *b - *c0 : *c0 - *a);
        };
        glm::dvec3 n(0.0);
        if (c0) {
          const auto dx = side(l, r), dy = side(u, w);
          if (dx && dy) n = glm::cross(*dx, *dy);
        }
        if (glm::dot(n, points_[k]) > 0) n = -n;
        const double len = glm::length(n);
        normals_[k] = len > 0 ? n / len : glm::dvec3(0.0);
        if (!(len > 0)) footprint_[k] = 0.0f;  // no surface to judge
      }
    sample_visibility_.resize(size_t(grid_.size()));
    sample_ready_.assign(size_t(grid_.size()), 0);
    query_visibility_.resize(points_.size());
  }

  Status prepare(const VirtualLight& light, FrameInfo* info) override {
    interpolant_->weights(info->query, &info->weights);
    auto count = source_.blend_inputs(info->weights, light, info, inputs_, samples_, share_);
    if (!count) return count.error();
    count_ = *count;
    extra_ = 0;
    judged_ = false;
    // One image (a captured light, or the only one loaded): nothing to choose between.
    if (count_ < 2 || !info->query.lit) return {};
    judged_ = true;
    for (int i = 0; i < count_; ++i) visibility_[i] = &sample_visibility(samples_[i]);
    const glm::dvec3 toward =
        directional_ ? glm::normalize(info->query.index_point) : glm::dvec3(0);
    march(directional_, light.position, toward, &query_visibility_);
    // The next nearest lights, for pixels where none of delaunay's agrees (a shadow the query
    // has and none of them), when there are such pixels: inverse-square-distance weights. Not
    // while frames must not wait for images (stand-ins).
    if (stand_ins_) return {};
    bool none_agrees = false;
    for (size_t k = 0; k < query_visibility_.size() && !none_agrees; ++k)
      none_agrees = delaunay_agreeing(k) == 0;
    if (!none_agrees) return {};
    int idx[kSlots + 3];
    double dist[kSlots + 3];
    const int k = grid_.knn(info->query.index_point, kSlots + 3, idx, dist);
    for (int j = 0; j < k && kDelaunaySlots + extra_ < kSlots; ++j) {
      if (std::find(samples_, samples_ + count_, idx[j]) != samples_ + count_) continue;
      auto px = source_.pixels(idx[j]);
      if (!px) return px.error();
      const int slot = kDelaunaySlots + extra_++;
      const float share = float(1.0 / (dist[j] * dist[j] + 1e-12));
      inputs_[slot].pixels = *px;
      scaled_weights(share, source_.scale(idx[j], light), inputs_[slot].weight);
      share_[slot] = std::isfinite(share) ? share : 0.0f;
      samples_[slot] = idx[j];
      visibility_[slot] = &sample_visibility(idx[j]);
    }
    return {};
  }

  void fill_rows(int y0, int y1, float* S) const override {
    const size_t row = size_t(width_) * 3;
    for (int y = y0; y < y1; ++y) {
      const size_t at = size_t(y) * row;
      if (!judged_) {  // nothing judged this frame: delaunay's blend
        blend_span(inputs_, count_, at, at + row, S);
        continue;
      }
      // Runs of lattice pixels whose agreeing images are the same: all of them (delaunay's
      // blend) or fewer (renormalised).
      const size_t vrow = size_t(y / step_) * vis_w_;
      int x = 0;
      while (x < width_) {
        const int vx = x / step_;
        // A run: the same agreeing images and the same query visibility.
        const uint16_t mask = agreeing(vrow + size_t(vx));
        const uint8_t state = query_visibility_[vrow + size_t(vx)];
        int end = std::min(width_, (vx + 1) * step_);
        while (end < width_ && agreeing(vrow + size_t(end / step_)) == mask &&
               query_visibility_[vrow + size_t(end / step_)] == state)
          end = std::min(width_, end + step_);
        const size_t b = at + size_t(x) * 3, e = at + size_t(end) * 3;
        if (mask == all_delaunay()) {
          blend_span(inputs_, count_, b, e, S);
        } else {
          const bool lit = query_visibility_[vrow + size_t(vx)] == kLit;
          for (size_t q = b; q < e; q += 3) blend_pixel(mask, lit, q, S + q);
        }
        x = end;
      }
    }
  }

  // One pixel (values q..q+2) where the images of `mask` agree with the query's visibility
  // (`lit`) and delaunay's others do not: each of those is left out when the photograph shows
  // the shadow the map says it has (darker than kShadowRatio times the agreeing images' mean
  // where the query is lit; brighter than that mean over kShadowRatio where it is not), else
  // kept, since the map's shadow is not in it (a self-shadow of shading alone, or a wrong map).
  void blend_pixel(uint16_t mask, bool lit, size_t q, float* out) const {
    float value[kSlots][3], lum[kSlots];
    for (int i = 0; i < kSlots; ++i) {
      if (!(mask & (1u << i)) && i >= count_) continue;
      const float inv = share_[i] > 0 ? 1.0f / share_[i] : 0.0f;
      for (int c = 0; c < 3; ++c) {
        const float v = half_to_float(inputs_[i].pixels[q + size_t(c)]);
        value[i][c] = std::isfinite(v) ? inputs_[i].weight[c] * inv * v : 0.0f;
      }
      lum[i] = 0.2126f * value[i][0] + 0.7152f * value[i][1] + 0.0722f * value[i][2];
    }
    float agree = 0, agree_share = 0;
    int agreeing_images = 0;
    for (int i = 0; i < kSlots; ++i)
      if (mask & (1u << i))
        agree += share_[i] * lum[i], agree_share += share_[i], ++agreeing_images;
    agree = agree_share > 0 ? agree / agree_share : 0.0f;
    float sum[3] = {0, 0, 0}, total = 0;
    for (int i = 0; i < kSlots; ++i) {
      const bool in_mask = mask & (1u << i);
      if (!in_mask && i >= count_) continue;  // an extra image that does not agree
      const bool keep =
          in_mask || (lit ? !(lum[i] < kShadowRatio * agree) : !(lum[i] * kShadowRatio > agree));
      if (!keep) continue;
      // Delaunay's images kept beside extra ones weigh as the extras' mean share.
      const float w = in_mask || mask < (1u << kDelaunaySlots)
                          ? share_[i]
                          : agree_share / float(std::max(agreeing_images, 1));
      total += w;
      for (int c = 0; c < 3; ++c) sum[c] += w * value[i][c];
    }
    for (int c = 0; c < 3; ++c) out[c] = total > 0 ? sum[c] / total : 0.0f;
  }

  size_t bytes_held() const override {
    size_t b = points_.size() * (2 * sizeof(glm::dvec3) + sizeof(float) + 1) +
               depth_.size() * sizeof(float) + sample_ready_.size() +
               sample_visibility_.size() * sizeof(std::vector<uint8_t>);
    for (const auto& v : sample_visibility_) b += v.size();
    return b;
  }

 private:
  // Whether slot `slot`'s visibility at lattice pixel k agrees with the query's.
  bool agrees(int slot, size_t k) const {
    const uint8_t q = query_visibility_[k], v = (*visibility_[slot])[k];
    return v == q || v == kUnjudged || q == kUnjudged;
  }
  // Delaunay's images that agree at lattice pixel k (bit = slot).
  uint16_t delaunay_agreeing(size_t k) const {
    uint16_t mask = 0;
    for (int i = 0; i < count_; ++i)
      if (agrees(i, k)) mask |= uint16_t(1u << i);
    return mask;
  }
  // The images whose visibility at lattice pixel k agrees with the query's (bit = slot):
  // delaunay's that do; where none does, the extra ones that do; else all of delaunay's.
  uint16_t agreeing(size_t k) const {
    uint16_t mask = delaunay_agreeing(k);
    if (mask) return mask;
    for (int i = kDelaunaySlots; i < kDelaunaySlots + extra_; ++i)
      if (agrees(i, k)) mask |= uint16_t(1u << i);
    return mask ? mask : all_delaunay();
  }
  uint16_t all_delaunay() const { return uint16_t((1u << count_) - 1u); }

  // Captured light `sample`'s visibility, made on its first use (prepare: one thread).
  const std::vector<uint8_t>& sample_visibility(int sample) {
    if (!sample_ready_[size_t(sample)]) {
      const LightSample& s = grid_.sample(sample);
      march(directional_, s.position, directional_ ? glm::normalize(s.direction) : glm::dvec3(0),
            &sample_visibility_[size_t(sample)]);
      sample_ready_[size_t(sample)] = 1;
    }
    return sample_visibility_[size_t(sample)];
  }

  // Visibility of every lattice pixel's surface point from a point light at `position`, or from
  // the distant direction `toward` (unit, towards the light; both rig frame): kLit, kShadowed,
  // or kUnjudged (no surface there, or one facing away from the light). Marched in the camera
  // frame (the camera at the origin, looking along +z).
  void march(bool distant, const glm::dvec3& position, const glm::dvec3& toward,
             std::vector<uint8_t>* out) const {
    out->assign(points_.size(), kUnjudged);
    const Camera& cam = source_.camera();
    const glm::dvec3 light = rotation_ * position + translation_, along = rotation_ * toward;
    tbb::parallel_for(0, vis_h_, [&](int j) {
      for (int i = 0; i < vis_w_; ++i) {
        const size_t k = size_t(j) * vis_w_ + i;
        const double f = footprint_[k];
        if (!(f > 0)) continue;
        const glm::dvec3 X = points_[k];
        glm::dvec3 l = along;
        double reach = 1e300;
        if (!distant) {
          const glm::dvec3 to = light - X;
          reach = glm::length(to);
          if (!(reach > 0)) continue;
          l = to / reach;
        }
        if (!(glm::dot(normals_[k], l) > kGrazing)) continue;  // attached: unjudged
        (*out)[k] = kLit;
        // Steps of about one lattice pixel at the start, growing by 1/16 of one a step (640
        // lattice pixels in 128 steps); from a few pixels out (no self-shadow on a slanted
        // surface), the map's surface must stand in front of the marched point by more than a
        // few pixel sizes to occlude it. The march ends lit once the point leaves the image,
        // passes the light, or is nearer the camera than every surface of the map.
        // In floats, distances compared squared (no square root a step).
        const float stride = float(f * step_), tolerance = float(3.0 * f * step_);
        const float near = float(nearest_) - tolerance, near2 = near > 0 ? near * near : -1.0f;
        const glm::vec3 Xf(X), lf(l);
        const float fx = float(cam.fx), fy = float(cam.fy), cx = float(cam.cx), cy = float(cam.cy),
                    far = float(std::min(reach, 1e30));
        for (int n = kFirstStep; n < kMaxSteps; ++n) {
          const float t = stride * (float(n) + float(n * n) / 32.0f);
          if (t >= far) break;
          const glm::vec3 Y = Xf + t * lf;
          const float dy2 = glm::dot(Y, Y);
          if (dy2 < near2 || Y.z <= 1e-12f) break;
          const float iz = 1.0f / Y.z, u = fx * Y.x * iz + cx, v = fy * Y.y * iz + cy;
          if (!(u >= 0 && v >= 0 && u < float(width_) && v < float(height_))) break;
          const float ds = depth_[size_t(v) * width_ + size_t(u)];
          if (ds > 0 && (ds + tolerance) * (ds + tolerance) < dy2) {
            (*out)[k] = kShadowed;
            break;
          }
        }
      }
    });
  }

  ImageSource source_;
  std::unique_ptr<Interpolant> interpolant_;
  const LightGrid& grid_;
  std::vector<float> depth_;  // the map: distance along each pixel's ray (0: none)
  glm::dmat3 rotation_{1.0};  // rig to camera frame
  glm::dvec3 translation_{0.0};
  int width_ = 0, height_ = 0, step_ = 1, vis_w_ = 0, vis_h_ = 0;
  bool directional_ = false;
  double nearest_ = 1e300;           // the map's nearest surface to the camera
  std::vector<glm::dvec3> points_;   // per lattice pixel, the surface point it sees (camera)
  std::vector<glm::dvec3> normals_;  // per lattice pixel, the surface normal (camera frame)
  std::vector<float> footprint_;     // per lattice pixel, a pixel's size there (0: no surface)
  std::vector<std::vector<uint8_t>> sample_visibility_;  // per grid sample, once made
  std::vector<char> sample_ready_;
  std::vector<uint8_t> query_visibility_;
  static constexpr int kDelaunaySlots = 3, kSlots = 6;  // delaunay's, then the extra ones
  BlendInput inputs_[kSlots];
  float share_[kSlots] = {};
  int samples_[kSlots] = {};
  const std::vector<uint8_t>* visibility_[kSlots] = {};
  int count_ = 0, extra_ = 0;
  bool judged_ = false;  // this frame's visibility made (two images or more, the query lit)
  bool stand_ins_ = false;
};

Expected<std::unique_ptr<FrameProducer>> make(const MethodContext& c) {
  auto depth = c.package.depth();
  if (!depth) return depth.error();
  if (!*depth)
    return Error{c.package.path().string() +
                 ": depth-shadows needs the package's depth map (manifest field depth; "
                 "synthetic packages have one)"};
  auto spec = parse_method("delaunay");
  if (!spec) return spec.error();
  return std::unique_ptr<FrameProducer>(
      new DepthShadows(c, make_interpolant(c.grid, *spec), **depth));
}

}  // namespace

extern constinit const MethodEntry kDepthShadows{
    .name = "depth-shadows",
    .description =
        "delaunay's three images, each pixel blending those whose shadow there agrees with the "
        "query's, the shadows cast from the package's depth map (synthetic packages have one)",
    .traits = {.exact_at_samples = true, .continuous = false, .display_space = false},
    .in_default_set = false,
    .make = make,
};

}  // namespace vlight::lightfield::methods
