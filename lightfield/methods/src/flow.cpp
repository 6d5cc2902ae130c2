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
#include <deque>
#include <map>

#include "frame_producer.h"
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
    computed_.resize(missing.size());
    std::vector<std::string> errors(missing.size());
    tbb::parallel_for(size_t(0), missing.size(), [&](size_t k) {
      auto ia = c.package.image(to_package_[size_t(missing[k].first)]);
      auto ib = c.package.image(to_package_[size_t(missing[k].second)]);
      if (!ia || !ib) {
        errors[k] = (!ia ? ia : ib).message();
        return;
      }
      auto f = light_flow_field(**ia, **ib, field_w_, field_h_, scale_);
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
    // The reference that keeps texture and outlines in place: each pixel's brightest value
    // over the images (the images' content is moved as a ratio to it).
    Image top(width_, height_, 3);
    for (int i = 0; i < c.grid.size(); ++i) {
      auto im = c.package.image(to_package_[size_t(i)]);
      if (!im) return im.error();
      for (size_t p = 0; p < top.pixels.size(); ++p)
        top.pixels[p] = std::max(top.pixels[p], half_to_float((*im)->pixels[p]));
    }
    reference_ = std::move(top.pixels);
    inverse_reference_.resize(reference_.size());
    for (size_t p = 0; p < reference_.size(); ++p)  // 0 where no image is lit (none is there)
      inverse_reference_[p] = reference_[p] > 1e-6f ? 1.0f / reference_[p] : 0.0f;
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
      for (int c = 0; c < 3; ++c) {
        const float v = float(w.weight * s[c]);
        in.weight[c] = plain.weight[c] = std::isfinite(v) ? v : 0.0f;
      }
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
    // pixels), in parallel over the field's rows.
    for (int i = 0; i < count_; ++i) {
      moved_[i] = false;
      for (int j = 0; j < count_; ++j) moved_[i] = moved_[i] || edges_[i][j].field;
    }
    tbb::parallel_for(0, field_h_, [&](int y) {
      for (int i = 0; i < count_; ++i) {
        if (!moved_[i]) continue;
        float* d = &displacement_[size_t(i)][size_t(y) * field_w_ * 2];
        std::fill(d, d + size_t(field_w_) * 2, 0.0f);
        // The motion scaled by its reliability: an unreliable one moves nothing.
        for (int j = 0; j < count_; ++j) {
          const Edge& e = edges_[i][j];
          if (!e.field) continue;
          const float w = inputs_[j].share * e.sign;
          const uint16_t* f = &e.field->pixels[size_t(y) * field_w_ * 3];
          for (int x = 0; x < field_w_; ++x) {
            const float mx = half_float(f[3 * x]), my = half_float(f[3 * x + 1]),
                        c = half_float(f[3 * x + 2]);
            // A damaged field (non-finite, or beyond any image) moves nothing (NaN fails too).
            if (!(std::abs(mx) <= most_motion_ && std::abs(my) <= most_motion_ && c >= 0 && c <= 1))
              continue;
            d[2 * x] += w * c * mx;
            d[2 * x + 1] += w * c * my;
          }
        }
      }
    });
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

  // Pixels [x0, x1) of row y (field row fy), moved: out is the row's first pixel. Each image is
  // read at the nearest pixel to x - d_i(x) (d_i bilinear in the field), as a ratio to the
  // reference there, times the reference here.
  void moving_pixels(int y, float fy, int x0, int x1, float* out) const {
    const float inv = 1.0f / float(scale_);
    const float cy = std::clamp(fy, 0.0f, float(field_h_ - 1));
    const int r0 = int(cy), r1 = std::min(r0 + 1, field_h_ - 1);
    const float ay = cy - float(r0);
    const float* ref = reference_.data();
    const float* inverse = inverse_reference_.data();
    for (int x = x0; x < x1; ++x) {
      const float cx = std::clamp((float(x) + 0.5f) * inv - 0.5f, 0.0f, float(field_w_ - 1));
      const int c0 = int(cx), c1 = std::min(c0 + 1, field_w_ - 1);
      const float ax = cx - float(c0);
      const float w00 = (1 - ax) * (1 - ay), w01 = ax * (1 - ay), w10 = (1 - ax) * ay,
                  w11 = ax * ay;
      const size_t here = (size_t(y) * width_ + x) * 3;
      float rgb[3] = {0, 0, 0};
      for (int i = 0; i < count_; ++i) {
        const uint16_t* img = inputs_[i].image->pixels.data();
        size_t at = here;
        if (moved_[i]) {
          const float* d = displacement_[size_t(i)].data();
          const size_t f00 = (size_t(r0) * field_w_ + c0) * 2,
                       f01 = (size_t(r0) * field_w_ + c1) * 2;
          const size_t f10 = (size_t(r1) * field_w_ + c0) * 2,
                       f11 = (size_t(r1) * field_w_ + c1) * 2;
          const float dx = w00 * d[f00] + w01 * d[f01] + w10 * d[f10] + w11 * d[f11];
          const float dy =
              w00 * d[f00 + 1] + w01 * d[f01 + 1] + w10 * d[f10 + 1] + w11 * d[f11 + 1];
          // A NaN fails the first compare and becomes 0: never an undefined conversion.
          const int sx = int(clamp_nan0(float(x) - dx, float(width_ - 1)) + 0.5f);
          const int sy = int(clamp_nan0(float(y) - dy, float(height_ - 1)) + 0.5f);
          at = (size_t(sy) * width_ + sx) * 3;
        }
        for (int c = 0; c < 3; ++c) {
          float v = half_float(img[at + c]);
          if (at != here) {  // the moved read, as a ratio to the reference there, times it here
            // The ratio in [0, 1] (a negative or non-finite pixel gives 0).
            v = clamp_nan0(v * inverse[at + c], 1.0f) * ref[here + c];
          }
          rgb[c] += inputs_[i].weight[c] * v;
        }
      }
      for (int c = 0; c < 3; ++c) out[3 * x + c] = rgb[c];
    }
  }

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
  float most_motion_ = 0;                        // pixels; a field's motion beyond it is damage
  std::map<std::pair<int, int>, Field> fields_;  // grid sample pairs (i < j)
  std::deque<HalfImage> computed_;
  std::vector<float> reference_, inverse_reference_;         // RGB, the image's size
  std::map<const HalfImage*, std::vector<uint8_t>> moving_;  // per field, its moving tiles
  int tiles_x_ = 1, tiles_y_ = 1;
  BlendInput plain_[3];
  // Per selected image, at each field pixel: its displacement (dx, dy).
  std::vector<float> displacement_[3];
  bool moved_[3] = {false, false, false};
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
