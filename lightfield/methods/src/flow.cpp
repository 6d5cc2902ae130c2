// flow: relighting between captured lights that moves shadows instead of cross-fading them
// (issue 13). delaunay's three images, each moved towards the query by its barycentric share of
// the light-space flow to the other two (light_flow.h), then blended:
//   S(x) = sum_i w_i s_i I_i(x - d_i(x)),   d_i = sum_{j != i} w_j F_ij(x),
// F_ij the motion of image i's content towards image j's (F_ji taken as -F_ij). At a captured
// light d = 0 (exact); a field's motion is scaled by its reliability, so where it is unreliable
// the pixel is delaunay's. The fields come from the package (vlight prepare PKG
// --flow) or are estimated at start-up for the pairs it lacks.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstring>
#include <deque>
#include <map>

#include "frame_producer.h"
#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/light_flow.h"

namespace vlight::lightfield::methods {
namespace {

// binary16 -> float inline (the per-pixel path calls it a dozen times a pixel): the exponent
// rebiased by one multiply, which also gets subnormals right; infinities and NaN kept.
inline float half_float(uint16_t h) {
  const uint32_t em = uint32_t(h & 0x7fffu) << 13;
  float f = std::bit_cast<float>(em) * 0x1p112f;
  if ((h & 0x7c00u) == 0x7c00u) f = std::bit_cast<float>(em | 0x7f800000u);
  return std::bit_cast<float>(std::bit_cast<uint32_t>(f) | (uint32_t(h & 0x8000u) << 16));
}

// v in [0, hi], NaN -> 0 (maxss / minss, no libm call).
inline float clamp_nan0(float v, float hi) {
  v = v > 0.0f ? v : 0.0f;
  return v < hi ? v : hi;
}

#if VLIGHT_X86_SIMD
// An RGB half-float pixel as 4 floats (the fourth 0), negative and NaN as 0, at most 65504.
__attribute__((target("avx2,f16c,fma"))) inline __m128 load_rgb_f16c(const uint16_t* p) {
  uint32_t rg;  // in registers: a 6-byte copy through memory stalls the load that follows
  std::memcpy(&rg, p, 4);
  const __m128 v = _mm_cvtph_ps(_mm_insert_epi16(_mm_cvtsi32_si128(int(rg)), p[2], 2));
  return _mm_min_ps(_mm_max_ps(v, _mm_setzero_ps()), _mm_set1_ps(65504.0f));  // max(NaN, 0) = 0
}
#endif

class Flow final : public FrameProducer {
 public:
  Flow(const MethodContext& c, std::unique_ptr<Interpolant> delaunay)
      : source_(c), interpolant_(std::move(delaunay)), to_package_(c.to_package) {
    const Camera& cam = source_.camera();
    width_ = cam.width, height_ = cam.height;
    most_motion_ = 2.0f * float(std::max(width_, height_));
  }

  // The fields of every pair of samples the triangulation joins: the package's, else estimated.
  Status load_fields(const MethodContext& c) {
    const Manifest& m = c.package.manifest();
    std::map<std::pair<int, int>, int> stored;  // package lights (a, b) -> edge
    if (m.flow)
      for (size_t e = 0; e < m.flow->edges.size(); ++e)
        stored[{m.flow->edges[e].a, m.flow->edges[e].b}] = int(e);
    scale_ = m.flow ? m.flow->scale : flow_scale_for(m.camera);
    field_w_ = flow_field_size(width_, scale_), field_h_ = flow_field_size(height_, scale_);
    inv_scale_ = 1.0f / float(scale_);
    std::vector<std::pair<int, int>> missing;
    for (auto [i, j] : flow_edges(c.grid)) {
      const int a = to_package_[size_t(i)], b = to_package_[size_t(j)];
      if (auto it = stored.find({a, b}); it != stored.end()) {
        auto f = c.package.flow_field(it->second);
        if (!f) return f.error();
        fields_[{i, j}] = {*f, 1.0f};
      } else if (auto it2 = stored.find({b, a}); it2 != stored.end()) {
        auto f = c.package.flow_field(it2->second);
        if (!f) return f.error();
        fields_[{i, j}] = {*f, -1.0f};
      } else {
        missing.push_back({i, j});
      }
    }
    std::vector<float> typical;
    if (!missing.empty()) {
      auto t = typical_luminance(
          c.grid.size(), [&](int i) { return c.package.image(to_package_[size_t(i)]); }, field_w_,
          field_h_);
      if (!t) return t.error();
      typical = std::move(*t);
    }
    computed_.resize(missing.size());
    std::vector<std::string> errors(missing.size());
    tbb::parallel_for(size_t(0), missing.size(), [&](size_t k) {
      auto ia = c.package.image(to_package_[size_t(missing[k].first)]);
      auto ib = c.package.image(to_package_[size_t(missing[k].second)]);
      if (!ia || !ib) {
        errors[k] = (!ia ? ia : ib).message();
        return;
      }
      auto f = light_flow_field(**ia, **ib, field_w_, field_h_, scale_, typical);
      if (!f) {
        errors[k] = f.message();
        return;
      }
      computed_[k] = to_half(*f);
    });
    for (const std::string& e : errors)
      if (!e.empty()) return Error{e};
    for (size_t k = 0; k < missing.size(); ++k) fields_[missing[k]] = {&computed_[k], 1.0f};
    // Per field, its tiles of kTile x kTile field pixels that move anything (with the tiles
    // around them: bilinear sampling reads a pixel beyond): the rest of a frame is delaunay's
    // blend, at its speed.
    tiles_x_ = (field_w_ + kTile - 1) / kTile, tiles_y_ = (field_h_ + kTile - 1) / kTile;
    for (std::vector<float>& d : displacement_) d.assign(size_t(field_w_) * field_h_ * 2, 0.0f);
    for (auto& [pair, field] : fields_) {
      std::vector<uint8_t>& moving = moving_[field.image];
      if (!moving.empty()) continue;
      std::vector<uint8_t> any(size_t(tiles_x_) * tiles_y_, 0);
      const HalfImage& f = *field.image;
      for (int y = 0; y < f.height; ++y)
        for (int x = 0; x < f.width; ++x) {
          const uint16_t* v = &f.pixels[(size_t(y) * f.width + x) * 3];
          if (std::abs(half_to_float(v[0])) > 1e-3f || std::abs(half_to_float(v[1])) > 1e-3f)
            any[size_t(y / kTile) * tiles_x_ + x / kTile] = 1;
        }
      moving.assign(any.size(), 0);
      for (int ty = 0; ty < tiles_y_; ++ty)
        for (int tx = 0; tx < tiles_x_; ++tx)
          for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx) {
              const int y = ty + dy, x = tx + dx;
              if (y >= 0 && x >= 0 && y < tiles_y_ && x < tiles_x_ && any[size_t(y) * tiles_x_ + x])
                moving[size_t(ty) * tiles_x_ + tx] = 1;
            }
    }
    return {};
  }

  Status prepare(const VirtualLight& light, FrameInfo* info) override {
    interpolant_->weights(info->query, &info->weights);
    count_ = 0;
    bool stand_in = false;
    for (const Weight& w : info->weights) {
      const int use = source_.image_sample(w.sample, info);
      if (use < 0) continue;  // nothing loaded yet: this light is left out
      stand_in = stand_in || use != w.sample;
      auto img = source_.image(use);
      if (!img) return img.error();
      Input& in = inputs_[count_];
      in.sample = use;
      in.image = *img;
      in.share = float(w.weight);
      const glm::dvec3 s = source_.scale(use, light);
      BlendInput& plain = plain_[count_++];
      plain.pixels = (*img)->pixels.data();
      scaled_weights(w.weight, s, in.weight);
      std::copy(in.weight, in.weight + 3, plain.weight);
    }
    // The fields between the selected images (none with a stand-in: its fields are another's).
    for (int i = 0; i < count_; ++i)
      for (int j = 0; j < count_; ++j) {
        Edge& e = edges_[i][j];
        e = {};
        if (i == j || stand_in) continue;
        const int a = inputs_[i].sample, b = inputs_[j].sample;
        auto it = fields_.find({std::min(a, b), std::max(a, b)});
        if (it == fields_.end()) continue;  // not joined by the triangulation: no motion
        e.field = it->second.image;
        e.sign = (a < b ? 1.0f : -1.0f) * it->second.sign;
        e.moving = moving_.at(e.field).data();
      }
    // Each image's displacement at the fields' pixels, d_i = sum_j w_j F_ij (full-resolution
    // pixels), in parallel over the field's rows; only on the tiles where one of its fields
    // moves anything (the rest stays 0: tiles written for the last frame are cleared).
    for (int i = 0; i < count_; ++i) {
      moved_[i] = false;
      std::vector<uint8_t>& tiles = tiles_now_[i];
      tiles.assign(size_t(tiles_x_) * tiles_y_, 0);
      for (int j = 0; j < count_; ++j) {
        if (!edges_[i][j].field) continue;
        moved_[i] = true;
        for (size_t t = 0; t < tiles.size(); ++t) tiles[t] |= edges_[i][j].moving[t];
      }
      if (tiles_written_[i].size() != tiles.size()) tiles_written_[i].assign(tiles.size(), 1);
    }
    tbb::parallel_for(0, field_h_, [&](int y) {
      const size_t row = size_t(y / kTile) * tiles_x_;
      for (int i = 0; i < count_; ++i) {
        if (!moved_[i]) continue;
        for (int tx = 0; tx < tiles_x_; ++tx) {
          const bool now = tiles_now_[i][row + tx];
          if (!now && !tiles_written_[i][row + tx]) continue;
          const int xa = tx * kTile, xb = std::min(xa + kTile, field_w_);
          float* d = &displacement_[size_t(i)][(size_t(y) * field_w_ + xa) * 2];
          std::fill(d, d + size_t(xb - xa) * 2, 0.0f);
          if (!now) continue;
          // The motion scaled by its reliability: an unreliable one moves nothing.
          for (int j = 0; j < count_; ++j) {
            const Edge& e = edges_[i][j];
            if (!e.field) continue;
            const float w = inputs_[j].share * e.sign;
            const uint16_t* f = &e.field->pixels[(size_t(y) * field_w_ + xa) * 3];
            for (int x = 0; x < xb - xa; ++x) {
              const float mx = half_float(f[3 * x]), my = half_float(f[3 * x + 1]),
                          c = half_float(f[3 * x + 2]);
              // A damaged field (non-finite, or beyond any image) moves nothing (NaN fails too).
              if (!(std::abs(mx) <= most_motion_ && std::abs(my) <= most_motion_ && c >= 0 &&
                    c <= 1))
                continue;
              d[2 * x] += w * c * mx;
              d[2 * x + 1] += w * c * my;
            }
          }
        }
      }
    });
    for (int i = 0; i < count_; ++i)
      if (moved_[i]) tiles_written_[i] = tiles_now_[i];
    return {};
  }

  void fill_rows(int y0, int y1, float* S) const override {
    const float inv = 1.0f / float(scale_);
    const int span = kTile * scale_;  // output pixels a tile column covers
    for (int y = y0; y < y1; ++y) {
      float* out = S + size_t(y) * width_ * 3;
      const float fy = (float(y) + 0.5f) * inv - 0.5f;
      const int ty = std::clamp(int(fy) / kTile, 0, tiles_y_ - 1);
      for (int x0 = 0; x0 < width_; x0 += span) {
        const int x1 = std::min(x0 + span, width_), tx = std::min(x0 / span, tiles_x_ - 1);
        bool moves = false;
        for (int i = 0; i < count_; ++i)
          for (int j = i + 1; j < count_; ++j)
            moves =
                moves || (edges_[i][j].field && edges_[i][j].moving[size_t(ty) * tiles_x_ + tx]);
        if (!moves) {  // delaunay's blend
          blend_span(plain_, count_, (size_t(y) * width_ + x0) * 3, (size_t(y) * width_ + x1) * 3,
                     S);
          continue;
        }
        moving_pixels(y, fy, x0, x1, out);
      }
    }
  }

  // Where each selected image is read for pixel x of row y: the nearest pixel to x - d_i(x),
  // d_i bilinear in the field (field row r0 + ay, the next r1), as offsets into the image;
  // false when every image is read in place.
  bool sources(int y, int r0, int r1, float ay, int x, size_t here, size_t at[3]) const {
    const float cx = std::clamp((float(x) + 0.5f) * inv_scale_ - 0.5f, 0.0f, float(field_w_ - 1));
    const int c0 = int(cx), c1 = std::min(c0 + 1, field_w_ - 1);
    const float ax = cx - float(c0);
    const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay), w10 = (1 - ax) * ay, w11 = ax * ay;
    const size_t f00 = (size_t(r0) * field_w_ + c0) * 2, f01 = (size_t(r0) * field_w_ + c1) * 2;
    const size_t f10 = (size_t(r1) * field_w_ + c0) * 2, f11 = (size_t(r1) * field_w_ + c1) * 2;
    bool any = false;
    for (int i = 0; i < count_; ++i) {
      at[i] = here;
      if (!moved_[i]) continue;
      const float* d = displacement_[size_t(i)].data();
      const float dx = w00 * d[f00] + w01 * d[f01] + w10 * d[f10] + w11 * d[f11];
      const float dy = w00 * d[f00 + 1] + w01 * d[f01 + 1] + w10 * d[f10 + 1] + w11 * d[f11 + 1];
      // A NaN fails the first compare and becomes 0: never an undefined conversion.
      const int sx = int(clamp_nan0(float(x) - dx, float(width_ - 1)) + 0.5f);
      const int sy = int(clamp_nan0(float(y) - dy, float(height_ - 1)) + 0.5f);
      at[i] = (size_t(sy) * width_ + sx) * 3;
      any = any || at[i] != here;
    }
    return any;
  }

  // Pixels [x0, x1) of row y (field row fy), moved: out is the row's first pixel. Each image is
  // read where sources() says, as a ratio to the brightest of the selected images there,
  // times the brightest of them here: what moves is the shadow (how far under lit a pixel
  // is), while the texture and outlines stay in place. The brightest of these three, not of
  // every image: another light's highlight is not painted. Negative or non-finite pixels read
  // as 0.
  void moving_pixels(int y, float fy, int x0, int x1, float* out) const {
#if VLIGHT_X86_SIMD
    if (detail::have_avx2_fma_f16c()) return moving_pixels_avx2(y, fy, x0, x1, out);
#endif
    const float cy = std::clamp(fy, 0.0f, float(field_h_ - 1));
    const int r0 = int(cy), r1 = std::min(r0 + 1, field_h_ - 1);
    const float ay = cy - float(r0);
    const uint16_t* img[3] = {nullptr, nullptr, nullptr};
    for (int i = 0; i < count_; ++i) img[i] = inputs_[i].image->pixels.data();
    // The selected images' RGB at offset `at`, and their brightest.
    auto read = [&](size_t at, float rgb[3][3], float lit[3]) {
      lit[0] = lit[1] = lit[2] = 0.0f;
      for (int j = 0; j < count_; ++j)
        for (int c = 0; c < 3; ++c) {
          rgb[j][c] = clamp_nan0(half_float(img[j][at + c]), 65504.0f);
          lit[c] = std::max(lit[c], rgb[j][c]);
        }
    };
    for (int x = x0; x < x1; ++x) {
      const size_t here = (size_t(y) * width_ + x) * 3;
      size_t at[3];
      const bool any = sources(y, r0, r1, ay, x, here, at);
      float v[3][3], lit_here[3];
      read(here, v, lit_here);
      float rgb[3] = {0, 0, 0};
      for (int i = 0; i < count_; ++i) {
        if (any && at[i] != here) {
          float there[3][3], lit[3];
          read(at[i], there, lit);
          for (int c = 0; c < 3; ++c)
            v[i][c] = lit[c] > 1e-20f ? std::min(there[i][c] / lit[c], 1.0f) * lit_here[c] : 0.0f;
        }
        for (int c = 0; c < 3; ++c) rgb[c] += inputs_[i].weight[c] * v[i][c];
      }
      for (int c = 0; c < 3; ++c) out[3 * x + c] = rgb[c];
    }
  }

#if VLIGHT_X86_SIMD
  // moving_pixels with F16C: a pixel's RGB converted and its ratio formed 4 lanes at once.
  __attribute__((target("avx2,f16c,fma"))) void moving_pixels_avx2(int y, float fy, int x0, int x1,
                                                                   float* out) const {
    const float cy = std::clamp(fy, 0.0f, float(field_h_ - 1));
    const int r0 = int(cy), r1 = std::min(r0 + 1, field_h_ - 1);
    const float ay = cy - float(r0);
    const uint16_t* img[3] = {nullptr, nullptr, nullptr};
    __m128 weight[3];
    for (int i = 0; i < count_; ++i) {
      img[i] = inputs_[i].image->pixels.data();
      weight[i] = _mm_setr_ps(inputs_[i].weight[0], inputs_[i].weight[1], inputs_[i].weight[2], 0);
    }
    const __m128 zero = _mm_setzero_ps(), one = _mm_set1_ps(1.0f), tiny = _mm_set1_ps(1e-20f);
    for (int x = x0; x < x1; ++x) {
      const size_t here = (size_t(y) * width_ + x) * 3;
      size_t at[3];
      const bool any = sources(y, r0, r1, ay, x, here, at);
      __m128 v[3], lit_here = zero;
      for (int j = 0; j < count_; ++j)
        lit_here = _mm_max_ps(lit_here, v[j] = load_rgb_f16c(img[j] + here));
      __m128 rgb = zero;
      for (int i = 0; i < count_; ++i) {
        if (any && at[i] != here) {
          __m128 lit = zero, mine = zero;
          for (int j = 0; j < count_; ++j) {
            const __m128 t = load_rgb_f16c(img[j] + at[i]);
            lit = _mm_max_ps(lit, t);
            if (j == i) mine = t;
          }
          const __m128 ratio = _mm_and_ps(_mm_min_ps(_mm_div_ps(mine, _mm_max_ps(lit, tiny)), one),
                                          _mm_cmpgt_ps(lit, tiny));
          v[i] = _mm_mul_ps(ratio, lit_here);
        }
        rgb = _mm_fmadd_ps(weight[i], v[i], rgb);
      }
      alignas(16) float o[4];
      _mm_store_ps(o, rgb);
      out[3 * x] = o[0], out[3 * x + 1] = o[1], out[3 * x + 2] = o[2];
    }
  }
#endif

  size_t bytes_held() const override {
    size_t b = 0;
    for (const HalfImage& f : computed_) b += f.bytes();
    return b;
  }

 private:
  struct Input {
    int sample = 0;
    const HalfImage* image = nullptr;
    float share = 0;  // the barycentric weight
    float weight[3] = {0, 0, 0};
  };
  struct Field {
    const HalfImage* image = nullptr;
    float sign = 1.0f;  // F(i -> j) = sign * image, for the pair (i < j)
  };
  struct Edge {
    const HalfImage* field = nullptr;
    float sign = 1.0f;
    const uint8_t* moving = nullptr;  // its tiles that move anything
  };
  static constexpr int kTile = 8;
  ImageSource source_;
  std::unique_ptr<Interpolant> interpolant_;
  const std::vector<int>& to_package_;
  int width_ = 0, height_ = 0, scale_ = 1, field_w_ = 0, field_h_ = 0;
  float inv_scale_ = 1.0f;
  float most_motion_ = 0;                        // pixels; a field's motion beyond it is damage
  std::map<std::pair<int, int>, Field> fields_;  // grid sample pairs (i < j)
  std::deque<HalfImage> computed_;
  std::map<const HalfImage*, std::vector<uint8_t>> moving_;  // per field, its moving tiles
  int tiles_x_ = 1, tiles_y_ = 1;
  BlendInput plain_[3];
  // Per selected image, at each field pixel: its displacement (dx, dy).
  std::vector<float> displacement_[3];
  bool moved_[3] = {false, false, false};
  // Per slot, the tiles of its displacement this frame computes, and those holding non-zero
  // values from an earlier frame (all, at first: the buffer's content is unknown).
  std::vector<uint8_t> tiles_now_[3], tiles_written_[3];
  Input inputs_[3];
  Edge edges_[3][3];
  int count_ = 0;
};

Expected<std::unique_ptr<FrameProducer>> make(const MethodContext& c) {
  auto spec = parse_method("delaunay");
  if (!spec) return spec.error();
  auto f = std::make_unique<Flow>(c, make_interpolant(c.grid, *spec));
  if (Status s = f->load_fields(c); !s) return s.error();
  return std::unique_ptr<FrameProducer>(std::move(f));
}

}  // namespace

extern constinit const MethodEntry kFlow{
    .name = "flow",
    .description =
        "delaunay's three images moved towards the query along the light-space flow between "
        "them, then blended: shadows move instead of cross-fading (vlight prepare --flow stores "
        "the fields)",
    .traits = {.exact_at_samples = true,
               .continuous = true,
               .reads_all_images = true,
               .display_space = false},
    .in_default_set = false,
    .make = make,
};

}  // namespace vlight::lightfield::methods
