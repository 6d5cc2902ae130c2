// Blends in a working space, and light-space compression (issue 12, parts 2 and 3).
//
// Working space: each grid sample's image, normalised to unit light (ImageSource::scale), in
// scene-linear values or display-referred ones (the extended sRGB curve, as RTI tools fit and
// blend). A display-space frame is S = intensity * decode(sum_i w_i encode(I_i)).
//
// Light-space compression: the N working-space images F_i as their mean mu plus K principal
// planes over the light axis, F_i ~ mu + sum_k V_ki P_k, P_k = sum_i V_ki (F_i - mu), V the
// leading eigenvectors of the centred Gram matrix J G J (G = F F^T, J = I - 1 1^T / N). Since the
// weights sum to 1, a frame is mu + sum_k (sum_i w_i V_ki) P_k: K + 1 planes instead of N images.
// Given the interpolant's query moment M = E_Q[w(Q) w(Q)^T] over the domain, the planes are
// instead those that keep the most of the frames themselves, sum_i w_i(Q) F_i over the queries,
// rather than of the captured images (light_space_model below): the images' components that no
// query between the lights shows are the ones dropped.
// G is taken on a lattice of at most kGramLatticePixels pixels (every pixel of rti-icon's
// 402x395); the planes on every pixel.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <opencv2/core.hpp>

#include "frame_producer.h"

namespace vlight::lightfield::methods {

namespace {

// A sample's pixels, turned into working-space floats: out = table[c][h] (display) or
// scale[c] * linear(h).
struct SampleReader {
  const uint16_t* pixels = nullptr;
  const float* table[3] = {nullptr, nullptr, nullptr};
  float scale[3] = {1, 1, 1};
};

struct Readers {
  std::vector<SampleReader> samples;
  std::map<float, std::vector<float>> tables;  // display: one per distinct channel scale
  int width = 0, height = 0;
};

const std::vector<float>& linear_table() {
  static const std::vector<float> t = [] {
    std::vector<float> v(65536);
    for (uint32_t h = 0; h < 65536; ++h) {
      const float f = half_to_float(uint16_t(h));
      v[h] = std::isfinite(f) ? f : 0.0f;
    }
    return v;
  }();
  return t;
}

Expected<Readers> readers(const MethodContext& c, FitSpace space) {
  const ImageSource source(c);
  Readers r;
  r.width = source.camera().width;
  r.height = source.camera().height;
  const VirtualLight unit;
  const std::vector<float>& lin = linear_table();
  for (int s = 0; s < c.grid.size(); ++s) {
    auto px = source.pixels(s);
    if (!px) return px.error();
    SampleReader sr;
    sr.pixels = *px;
    const glm::dvec3 k = source.scale(s, unit);
    for (int ch = 0; ch < 3; ++ch) {
      sr.scale[ch] = float(k[ch]);
      if (space == FitSpace::kDisplay) {
        auto [it, fresh] = r.tables.try_emplace(sr.scale[ch]);
        if (fresh) {
          it->second.resize(65536);
          for (uint32_t h = 0; h < 65536; ++h) it->second[h] = srgb_encode(lin[h] * sr.scale[ch]);
        }
        sr.table[ch] = it->second.data();
      }
    }
    r.samples.push_back(sr);
  }
  return r;
}

// Elements [begin, end) (begin a multiple of 3) of sample `s`, every `step`-th pixel when step
// > 1 (a lattice row: begin at a pixel, `count` pixels), in the working space.
void read_pixels(const SampleReader& r, size_t first_pixel, size_t count, size_t step, float* out) {
  const std::vector<float>& lin = linear_table();
  for (size_t q = 0; q < count; ++q) {
    const uint16_t* h = r.pixels + 3 * (first_pixel + q * step);
    for (int ch = 0; ch < 3; ++ch)
      out[3 * q + ch] = r.table[ch] ? r.table[ch][h[ch]] : r.scale[ch] * lin[h[ch]];
  }
}

// A plane value as half float, clamped to its finite range (a dim capture's normalised HDR
// pixel can pass 65504): the blend assumes finite inputs.
uint16_t to_plane(float v) {
  return float_to_half(std::isfinite(v) ? std::clamp(v, -65504.0f, 65504.0f) : 0.0f);
}

float dot(const float* a, const float* b, size_t n) {
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  size_t e = 0;
  for (; e + 8 <= n; e += 8)
    for (int l = 0; l < 8; ++l) acc[l] += a[e + l] * b[e + l];
  float s = 0;
  for (; e < n; ++e) s += a[e] * b[e];
  for (float v : acc) s += v;
  return s;
}

class LightSpaceFrame final : public FrameProducer {
 public:
  LightSpaceFrame(std::unique_ptr<Interpolant> interpolant, LightSpaceModel model)
      : interpolant_(std::move(interpolant)), model_(std::move(model)) {}

  Status prepare(const VirtualLight& light, FrameInfo* info) override {
    interpolant_->weights(info->query, &info->weights);
    const bool display = model_.space == FitSpace::kDisplay;
    count_ = 0;
    auto add = [&](const HalfImage& plane, double beta) {
      if (beta == 0.0 || !std::isfinite(beta)) return;
      BlendInput& in = inputs_[count_++];
      in.pixels = plane.pixels.data();
      for (int ch = 0; ch < 3; ++ch) {
        const float v = float(display ? beta : beta * light.intensity[ch]);
        in.weight[ch] = std::isfinite(v) ? v : 0.0f;
      }
    };
    if (model_.coefficients.empty()) {  // every image a plane
      for (const Weight& w : info->weights) add(model_.planes[size_t(w.sample)], w.weight);
    } else if (model_.codes.empty()) {  // half-float principal planes (linear)
      const int planes = model_.plane_count();
      for (int p = 0; p < planes; ++p) {
        double beta = 0;
        const float* a = &model_.coefficients[size_t(p) * model_.lights];
        for (const Weight& w : info->weights) beta += w.weight * a[w.sample];
        add(model_.planes[size_t(p)], beta);
      }
    } else {  // 8-bit codes (display only): the scales into the weights, the offsets the bias
      double bias[3] = {0, 0, 0};
      const int planes = model_.plane_count();
      for (int p = 0; p < planes; ++p) {
        double beta = 0;
        const float* a = &model_.coefficients[size_t(p) * model_.lights];
        for (const Weight& w : info->weights) beta += w.weight * a[w.sample];
        if (beta == 0.0 || !std::isfinite(beta)) continue;
        BlendInput8& in = codes_[count_++];
        in.codes = model_.codes[size_t(p)].data();
        for (int ch = 0; ch < 3; ++ch) {
          const float v = float(beta * model_.code_scale[size_t(p)][size_t(ch)]);
          in.weight[ch] = std::isfinite(v) ? v : 0.0f;
          bias[ch] += beta * model_.code_offset[size_t(p)][size_t(ch)];
        }
      }
      for (int ch = 0; ch < 3; ++ch) bias_[ch] = std::isfinite(bias[ch]) ? float(bias[ch]) : 0.0f;
    }
    // Display: the light's intensity after the decode (linear: already in the weights).
    for (int ch = 0; ch < 3; ++ch) {
      const float v = float(light.intensity[ch]);
      epilogue_.scale[ch] = !display ? 1.0f : std::isfinite(v) ? v : 0.0f;
    }
    if (display) {
      epilogue_.table = srgb_decode_table(&epilogue_.segments);
      epilogue_.exact = srgb_decode;
      epilogue_.srgb = true;
    }
    return {};
  }

  void fill_rows(int y0, int y1, float* S) const override {
    const size_t row = size_t(model_.width) * 3;
    const size_t begin = size_t(y0) * row, end = size_t(y1) * row;
    if (!model_.codes.empty())
      return blend_span_u8(codes_, count_, bias_, epilogue_, begin, end, S);
    // Half-float planes: blend, then decode the rows while they are in cache (measured faster
    // than a decode fused into a pass over many images).
    blend_span(inputs_, count_, begin, end, S);
    if (model_.space == FitSpace::kDisplay) {
      srgb_decode_span(S + begin, end - begin, epilogue_.scale);
    } else if (!model_.coefficients.empty()) {  // a truncated expansion may dip below 0
      for (size_t j = begin; j < end; ++j) S[j] = S[j] > 0.0f ? S[j] : 0.0f;
    }
  }

  // Compressed models: the decode and Eq. 1 fused into the blend's pass.
  bool fill_rows_composited(int y0, int y1, const Eq1Layers& eq1, float* I) const override {
    const size_t row = size_t(model_.width) * 3;
    const size_t begin = size_t(y0) * row, end = size_t(y1) * row;
    if (model_.codes.empty()) return false;  // the driver composites fill_rows' S
    blend_span_u8(codes_, count_, bias_, epilogue_, begin, end, I, &eq1);
    return true;
  }

  size_t bytes_held() const override { return model_.bytes(); }
  MethodTuning tuning() const override { return interpolant_->tuning(); }

 private:
  std::unique_ptr<Interpolant> interpolant_;
  LightSpaceModel model_;
  BlendInput inputs_[kMaxBlendInputs];
  BlendInput8 codes_[kMaxBlendInputs];
  float bias_[3] = {0, 0, 0};
  BlendEpilogue epilogue_;
  int count_ = 0;
};

}  // namespace

size_t LightSpaceModel::bytes() const {
  size_t b = coefficients.size() * sizeof(float) + code_scale.size() * 6 * sizeof(float);
  for (const HalfImage& p : planes) b += p.bytes();
  for (const auto& c : codes) b += c.size();
  return b;
}

Expected<std::vector<double>> working_gram(const MethodContext& c, FitSpace space) {
  auto r = readers(c, space);
  if (!r) return r.error();
  const int n = c.grid.size();
  const int step =
      std::max(1, int(std::ceil(std::sqrt(double(r->width) * r->height / kGramLatticePixels))));
  const size_t cols = size_t((r->width + step - 1) / step);
  const int rows = (r->height + step - 1) / step;
  struct Scratch {
    std::vector<float> values;
    std::vector<double> gram;
  };
  tbb::enumerable_thread_specific<Scratch> scratch([&] {
    return Scratch{std::vector<float>(size_t(n) * cols * 3), std::vector<double>(size_t(n) * n)};
  });
  tbb::parallel_for(0, rows, [&](int lr) {
    Scratch& s = scratch.local();
    const size_t len = cols * 3;
    for (int i = 0; i < n; ++i)
      read_pixels(r->samples[size_t(i)], size_t(lr) * step * r->width, cols, size_t(step),
                  &s.values[size_t(i) * len]);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j <= i; ++j)
        s.gram[size_t(i) * n + j] +=
            dot(&s.values[size_t(i) * len], &s.values[size_t(j) * len], len);
  });
  std::vector<double> G(size_t(n) * n, 0.0);
  for (const Scratch& s : scratch)
    for (size_t e = 0; e < G.size(); ++e) G[e] += s.gram[e];
  for (int i = 0; i < n; ++i)
    for (int j = i + 1; j < n; ++j) G[size_t(i) * n + j] = G[size_t(j) * n + i];
  return G;
}

Expected<LightSpaceModel> light_space_model(const MethodContext& c, FitSpace space, int planes,
                                            const std::vector<double>* gram, bool codes,
                                            const std::vector<double>* query_moment) {
  const auto start = std::chrono::steady_clock::now();
  auto r = readers(c, space);
  if (!r) return r.error();
  const int n = c.grid.size();
  LightSpaceModel model;
  model.space = space;
  model.width = r->width;
  model.height = r->height;
  model.lights = n;
  const size_t row = size_t(r->width) * 3;
  auto plane = [&] {
    HalfImage h;
    h.width = r->width, h.height = r->height, h.channels = 3;
    h.pixels.resize(row * size_t(r->height));
    return h;
  };
  // Every image a plane: no compression asked for (planes <= 0), or none possible (planes >=
  // lights - 1, or fewer than two lights).
  if (planes <= 0 || planes >= n - 1 || n < 2) {
    model.planes.resize(size_t(n));
    tbb::parallel_for(0, n, [&](int i) {
      model.planes[size_t(i)] = plane();
      std::vector<float> buf(row);
      for (int y = 0; y < r->height; ++y) {
        read_pixels(r->samples[size_t(i)], size_t(y) * r->width, size_t(r->width), 1, buf.data());
        uint16_t* out = &model.planes[size_t(i)].pixels[size_t(y) * row];
        for (size_t e = 0; e < row; ++e) out[e] = to_plane(buf[e]);
      }
    });
    model.build_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return model;
  }
  std::vector<double> own;
  if (!gram) {
    auto g = working_gram(c, space);
    if (!g) return g.error();
    own = std::move(*g);
    gram = &own;
  }
  // The centred Gram matrix.
  cv::Mat G(n, n, CV_64F);
  std::vector<double> row_mean(size_t(n), 0.0);
  double all_mean = 0;
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) row_mean[size_t(i)] += (*gram)[size_t(i) * n + j] / n;
    all_mean += row_mean[size_t(i)] / n;
  }
  for (int i = 0; i < n; ++i)
    for (int j = 0; j < n; ++j)
      G.at<double>(i, j) =
          (*gram)[size_t(i) * n + j] - row_mean[size_t(i)] - row_mean[size_t(j)] + all_mean;
  // The planes P_p = sum_i A_pi (F_i - mu) and the frame's coefficients B (beta = B w).
  // Without a query moment: A = B = V, the leading eigenvectors of J G J. With one (M, n x n):
  // the planes that best keep the frames themselves over the queries, the leading eigenvectors
  // u_p of M^1/2 J G J M^1/2 (eigenvalues l_p): A_p = M^1/2 u_p, B_p = A_p J G J / l_p (the
  // frame's projection on planes that are orthogonal with squared norms l_p); each A_p then
  // scaled to unit length and B_p by the inverse (the planes keep the range V's have).
  cv::Mat root;  // M^1/2, or empty
  if (query_moment && query_moment->size() == size_t(n) * n) {
    cv::Mat Mm(n, n, CV_64F, const_cast<double*>(query_moment->data())), mv, mvec;
    cv::eigen(Mm, mv, mvec);
    cv::Mat scaled = mvec.clone();  // rows sqrt(mv_e) mvec_e: root = mvec^T scaled
    for (int e = 0; e < n; ++e) {
      const double r = std::sqrt(std::max(mv.at<double>(e), 0.0));
      scaled.row(e) *= r > 0 && std::isfinite(r) ? r : 0.0;
    }
    root = mvec.t() * scaled;
  }
  cv::Mat values, vectors;
  cv::eigen(root.empty() ? G : cv::Mat(root * G * root), values, vectors);  // descending, rows
  int k = 0;
  while (k < planes && values.at<double>(k) > 1e-12 * std::max(values.at<double>(0), 1e-300)) ++k;
  // (Distinct matrices: OpenCV writes a product into its destination's buffer when it fits. No
  // product of an empty matrix either, k = 0: images all alike, only the mean is left.)
  cv::Mat A = vectors.rowRange(0, k).clone(), B = A;
  if (!root.empty() && k > 0) {
    A = cv::Mat(A * root);  // rows: (M^1/2 u_p)^T
    B = cv::Mat(A * G);
    for (int p = 0; p < k; ++p) {
      const double len = cv::norm(A.row(p));
      const double a = len > 0 && std::isfinite(len) ? 1.0 / len : 0.0;
      for (int i = 0; i < n; ++i) {
        A.at<double>(p, i) *= a;
        B.at<double>(p, i) *= a > 0 ? len / values.at<double>(p) : 0.0;
      }
    }
  }
  // The coefficients: plane 0 is the mean (every light's coefficient 1), plane 1 + p the p-th
  // principal plane (light i's coefficient B_pi).
  model.coefficients.assign(size_t(k + 1) * n, 1.0f);
  std::vector<float> build(size_t(k) * n);
  for (int p = 0; p < k; ++p)
    for (int i = 0; i < n; ++i) {
      model.coefficients[size_t(p + 1) * n + i] = float(B.at<double>(p, i));
      build[size_t(p) * n + i] = float(A.at<double>(p, i));
    }
  model.planes.resize(size_t(k + 1));
  for (auto& p : model.planes) p = plane();
  tbb::enumerable_thread_specific<std::vector<float>> scratch(
      [&] { return std::vector<float>(size_t(n + 1) * row); });
  tbb::parallel_for(0, r->height, [&](int y) {
    std::vector<float>& buf = scratch.local();
    float* mean = &buf[size_t(n) * row];
    std::fill(mean, mean + row, 0.0f);
    for (int i = 0; i < n; ++i) {
      float* f = &buf[size_t(i) * row];
      read_pixels(r->samples[size_t(i)], size_t(y) * r->width, size_t(r->width), 1, f);
      for (size_t e = 0; e < row; ++e) mean[e] += f[e];
    }
    for (size_t e = 0; e < row; ++e) mean[e] /= float(n);
    for (int i = 0; i < n; ++i) {
      float* f = &buf[size_t(i) * row];
      for (size_t e = 0; e < row; ++e) f[e] -= mean[e];
    }
    const size_t at = size_t(y) * row;
    for (size_t e = 0; e < row; ++e) model.planes[0].pixels[at + e] = to_plane(mean[e]);
    // P_p = sum_i A_pi (F_i - mu), accumulated in the mean's place (no longer needed).
    for (int p = 0; p < k; ++p) {
      std::fill(mean, mean + row, 0.0f);
      for (int i = 0; i < n; ++i) {
        const float v = build[size_t(p) * n + i];
        const float* f = &buf[size_t(i) * row];
        for (size_t e = 0; e < row; ++e) mean[e] += v * f[e];
      }
      for (size_t e = 0; e < row; ++e)
        model.planes[size_t(p + 1)].pixels[at + e] = to_plane(mean[e]);
    }
  });
  // Display-space planes as 8-bit codes, per plane and channel over its range (display values
  // stay within a few units); scene-linear planes stay half floats, whose range HDR needs.
  if (space != FitSpace::kDisplay || !codes) {
    model.build_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    return model;
  }
  const int count = int(model.planes.size());
  model.codes.resize(size_t(count));
  model.code_scale.resize(size_t(count));
  model.code_offset.resize(size_t(count));
  tbb::parallel_for(0, count, [&](int p) {
    const std::vector<uint16_t>& h = model.planes[size_t(p)].pixels;
    const std::vector<float>& lin = linear_table();
    float lo[3] = {HUGE_VALF, HUGE_VALF, HUGE_VALF}, hi[3] = {-HUGE_VALF, -HUGE_VALF, -HUGE_VALF};
    for (size_t e = 0; e < h.size(); ++e) {
      const float v = lin[h[e]];
      lo[e % 3] = std::min(lo[e % 3], v), hi[e % 3] = std::max(hi[e % 3], v);
    }
    float inv[3];
    for (int c = 0; c < 3; ++c) {
      if (!(hi[c] >= lo[c])) lo[c] = hi[c] = 0.0f;
      const float scale = (hi[c] - lo[c]) / 255.0f;
      model.code_scale[size_t(p)][size_t(c)] = scale;
      model.code_offset[size_t(p)][size_t(c)] = lo[c];
      inv[c] = scale > 0 ? 1.0f / scale : 0.0f;
    }
    std::vector<uint8_t>& q = model.codes[size_t(p)];
    q.resize(h.size());
    for (size_t e = 0; e < h.size(); ++e)
      q[e] = uint8_t(std::clamp(std::lround((lin[h[e]] - lo[e % 3]) * inv[e % 3]), 0L, 255L));
    model.planes[size_t(p)] = HalfImage();
  });
  model.planes.clear();
  model.build_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return model;
}

Expected<std::unique_ptr<FrameProducer>> light_space_images(
    const MethodContext& c, std::unique_ptr<Interpolant> interpolant, FitSpace space, int planes,
    const std::vector<double>* gram, const std::vector<double>* query_moment) {
  if (!interpolant) return Error{"internal: a weighted method without an interpolant"};
  auto model = light_space_model(c, space, planes, gram, /*codes=*/true, query_moment);
  if (!model) return model.error();
  return std::unique_ptr<FrameProducer>(
      new LightSpaceFrame(std::move(interpolant), std::move(*model)));
}

}  // namespace vlight::lightfield::methods
