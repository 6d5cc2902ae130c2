#include "vlight/lightfield/reflectance_model.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <opencv2/core.hpp>
#include <system_error>

#include "neural_model.h"
#include "vlight/lightfield/blend.h"
#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/detail/srgb_avx2.h"
#include "vlight/lightfield/exr_file.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/limits.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/progress.h"

namespace vlight::lightfield {
namespace fs = std::filesystem;

int ModelSpec::terms() const {
  switch (basis) {
    case Basis::kPtm:
      return 6;
    case Basis::kKernel:
      return order + 1;
    case Basis::kNeural:
      return 0;
    case Basis::kHsh:
      break;
  }
  return order * order;
}

std::string ModelSpec::name() const {
  switch (basis) {
    case Basis::kPtm:
      return "ptm";
    case Basis::kKernel:
      return "kernel:" + std::to_string(order);
    case Basis::kNeural:
      return order == 1 ? "neural-student" : "neural";
    case Basis::kHsh:
      break;
  }
  return "hsh:" + std::to_string(order);
}

Expected<ModelSpec> parse_model_spec(const std::string& text) {
  ModelSpec s;
  if (text == "ptm") {
    s.basis = ModelSpec::Basis::kPtm;
    return s;
  }
  if (text == "neural" || text == "neural-student") {  // order 1: the student decoder
    s.basis = ModelSpec::Basis::kNeural;
    s.order = text == "neural" ? 0 : 1;
    return s;
  }
  if (text == "hsh") return s;
  if (text.rfind("hsh:", 0) == 0) {
    const std::string n = text.substr(4);
    if (n == "2" || n == "3" || n == "4") {
      s.order = n[0] - '0';
      return s;
    }
    return Error{"method '" + text + "': the HSH order N must be 2, 3 or 4"};
  }
  if (text.rfind("kernel:", 0) == 0) {
    const std::string k = text.substr(7);
    char* end = nullptr;
    const long v = std::strtol(k.c_str(), &end, 10);
    if (k.empty() || *end != '\0' || k[0] == '+' || k[0] == '-' || v < 1 || v >= kMaxModelPlanes)
      return Error{"method '" + text + "': K must be 1 to " + std::to_string(kMaxModelPlanes - 1)};
    s.basis = ModelSpec::Basis::kKernel;
    s.order = int(v);
    return s;
  }
  return Error{"method '" + text +
               "': not a model (use ptm, hsh:N, kernel:K, neural or neural-student)"};
}

const char* to_string(FitSpace space) { return space == FitSpace::kLinear ? "linear" : "display"; }

Expected<FitSpace> parse_fit_space(const std::string& text) {
  if (text == "linear") return FitSpace::kLinear;
  if (text == "display") return FitSpace::kDisplay;
  return Error{"fit space '" + text + "': use linear or display"};
}

glm::dvec3 rig_to_rti_direction(const glm::dvec3& rig) { return {rig.x, -rig.y, -rig.z}; }
glm::dvec3 rti_to_rig_direction(const glm::dvec3& rti) { return {rti.x, -rti.y, -rti.z}; }

void basis_values(const ModelSpec& spec, const glm::dvec3& direction_rti, double* out) {
  if (spec.basis == ModelSpec::Basis::kKernel || spec.basis == ModelSpec::Basis::kNeural) {
    // their bases are FittedModel::basis_values' (neural: none)
    std::fill(out, out + spec.terms(), 0.0);
    return;
  }
  glm::dvec3 l = direction_rti;
  const double len = glm::length(l);
  l = len > 0 && std::isfinite(len) ? l / len : glm::dvec3(0, 0, 1);
  if (spec.basis == ModelSpec::Basis::kPtm) {
    // Malzbender et al. 2001, Eq. 2: a0 lu^2 + a1 lv^2 + a2 lu lv + a3 lu + a4 lv + a5.
    const double u = l.x, v = l.y;
    out[0] = u * u;
    out[1] = v * v;
    out[2] = u * v;
    out[3] = u;
    out[4] = v;
    out[5] = 1.0;
    return;
  }
  // Hemispherical harmonics (Gautron et al. 2004) in RTIViewer's numbering and normalisation.
  constexpr double kPi = 3.14159265358979323846;
  const double theta = std::min(std::acos(std::clamp(l.z, -1.0, 1.0)), kPi / 2 - 0.04);
  const double phi = std::atan2(l.y, l.x);
  const double ct = std::cos(theta), ct2 = ct * ct;
  const double s = std::sqrt(std::max(0.0, ct - ct2));
  const double cp = std::cos(phi), sp = std::sin(phi);
  out[0] = 1 / std::sqrt(2 * kPi);
  out[1] = std::sqrt(6 / kPi) * cp * s;
  out[2] = std::sqrt(3 / (2 * kPi)) * (-1 + 2 * ct);
  out[3] = std::sqrt(6 / kPi) * s * sp;
  if (spec.order < 3) return;
  out[4] = std::sqrt(30 / kPi) * std::cos(2 * phi) * (-ct + ct2);
  out[5] = std::sqrt(30 / kPi) * cp * (-1 + 2 * ct) * s;
  out[6] = std::sqrt(5 / (2 * kPi)) * (1 - 6 * ct + 6 * ct2);
  out[7] = std::sqrt(30 / kPi) * (-1 + 2 * ct) * s * sp;
  out[8] = std::sqrt(30 / kPi) * (-ct + ct2) * std::sin(2 * phi);
  if (spec.order < 4) return;
  const double s3 = s * s * s;
  out[9] = 2 * std::sqrt(35 / kPi) * std::cos(3 * phi) * s3;
  out[10] = std::sqrt(210 / kPi) * std::cos(2 * phi) * (-1 + 2 * ct) * (-ct + ct2);
  out[11] = 2 * std::sqrt(21 / kPi) * cp * s * (1 - 5 * ct + 5 * ct2);
  out[12] = std::sqrt(7 / (2 * kPi)) * (-1 + 12 * ct - 30 * ct2 + 20 * ct2 * ct);
  out[13] = 2 * std::sqrt(21 / kPi) * s * (1 - 5 * ct + 5 * ct2) * sp;
  out[14] = std::sqrt(210 / kPi) * (-1 + 2 * ct) * (-ct + ct2) * std::sin(2 * phi);
  out[15] = 2 * std::sqrt(35 / kPi) * s3 * std::sin(3 * phi);
}

float srgb_encode(float x) {
  if (!(x > 0.0f)) return 0.0f;
  return x <= 0.0031308f ? 12.92f * x : 1.055f * std::pow(x, 1.0f / 2.4f) - 0.055f;
}

float srgb_decode(float v) {
  if (!(v > 0.0f)) return 0.0f;
  return v <= 0.04045f ? v / 12.92f : std::pow((v + 0.055f) / 1.055f, 2.4f);
}

namespace {

// Per-bit-pattern tables: a half value in the fit space, without a scale.
struct HalfTables {
  std::vector<float> linear, display;
  HalfTables() : linear(65536), display(65536) {
    for (uint32_t h = 0; h < 65536; ++h) {
      float f = half_to_float(uint16_t(h));
      if (!std::isfinite(f)) f = 0.0f;
      linear[h] = f;
      display[h] = srgb_encode(f);
    }
  }
};
const HalfTables& half_tables() {
  static const HalfTables t;
  return t;
}

// srgb_decode on [0, 1] by linear interpolation in a 4096-segment table (error < 1e-6): the
// per-frame decode of display-space models.
struct DecodeTable {
  static constexpr int kSegments = 4096;
  std::array<float, kSegments + 2> v;
  DecodeTable() {
    for (int i = 0; i <= kSegments + 1; ++i) v[i] = srgb_decode(float(i) / kSegments);
  }
  float operator()(float x) const {
    if (!(x > 0.0f)) return 0.0f;
    if (x >= 1.0f) return srgb_decode(x);
    const float p = x * kSegments;
    const int i = int(p);
    const float f = p - float(i);
    return v[i] + f * (v[i + 1] - v[i]);
  }
};
const DecodeTable& decode_table() {
  static const DecodeTable t;
  return t;
}

// p[j] = s[j % 3] * srgb_decode(p[j]) for j in [0, count), p starting at a red value.
void decode_span_portable(float* p, size_t count, const float s[3]) {
  const DecodeTable& decode = decode_table();
  for (size_t j = 0; j < count; ++j) p[j] = s[j % 3] * decode(p[j]);
}

#if VLIGHT_X86_SIMD
// The same, eight values at a time: the curve without a table (detail/srgb_avx2.h); values at
// or above 1 (rare: brighter than white) go through the exact curve.
__attribute__((target("avx2,fma"))) void decode_span_avx2(float* p, size_t count,
                                                          const float s[3]) {
  // Interleaved RGB: a block of 24 values is three vectors with the channel pattern rotated.
  const __m256 scale[3] = {_mm256_setr_ps(s[0], s[1], s[2], s[0], s[1], s[2], s[0], s[1]),
                           _mm256_setr_ps(s[2], s[0], s[1], s[2], s[0], s[1], s[2], s[0]),
                           _mm256_setr_ps(s[1], s[2], s[0], s[1], s[2], s[0], s[1], s[2])};
  const __m256 zero = _mm256_setzero_ps(), one = _mm256_set1_ps(1.0f);
  size_t j = 0;
  for (; j + 24 <= count; j += 24) {
    for (int k = 0; k < 3; ++k) {
      float* q = p + j + 8 * k;
      const __m256 x = _mm256_max_ps(_mm256_loadu_ps(q), zero);  // NaN -> 0
      const __m256 over = _mm256_cmp_ps(x, one, _CMP_GE_OQ);
      const __m256 v = _mm256_mul_ps(
          detail::srgb_decode_unit_avx2(_mm256_min_ps(x, _mm256_set1_ps(0.99999994f))), scale[k]);
      _mm256_storeu_ps(q, v);
      if (int m = _mm256_movemask_ps(over)) {
        alignas(32) float raw[8];
        _mm256_store_ps(raw, x);
        for (int l = 0; l < 8; ++l)
          if (m & (1 << l)) q[l] = s[(j + 8 * k + l) % 3] * srgb_decode(raw[l]);
      }
    }
  }
  if (j < count) {
    const float rest[3] = {s[j % 3], s[(j + 1) % 3], s[(j + 2) % 3]};
    decode_span_portable(p + j, count - j, rest);
  }
}
#endif

}  // namespace

const float* srgb_decode_table(int* segments) {
  *segments = DecodeTable::kSegments;
  return decode_table().v.data();
}

void srgb_decode_span(float* p, size_t count, const float scale[3]) {
#if VLIGHT_X86_SIMD
  if (detail::have_avx2_fma_f16c()) return decode_span_avx2(p, count, scale);
#endif
  decode_span_portable(p, count, scale);
}

void FittedModel::evaluate_rows(const glm::dvec3& direction_rti, const glm::dvec3& intensity,
                                int row_begin, int row_end, float* out) const {
  if (spec.basis == ModelSpec::Basis::kNeural) {  // the decoder, then the display decode
    const size_t p0 = size_t(row_begin) * width, p1 = size_t(row_end) * width;
    const double len = glm::length(direction_rti);
    const glm::dvec3 l = len > 0 && std::isfinite(len) ? direction_rti / len : glm::dvec3(0, 0, 1);
    float* p = out + 3 * p0;
    neural.decode(l.x, l.y, p0, p1, p, spec.order == 1);
    const size_t count = 3 * (p1 - p0);
    for (size_t j = 0; j < count; ++j) p[j] = p[j] > 0.0f ? p[j] : 0.0f;  // also NaN -> 0
    const float s[3] = {float(intensity.x), float(intensity.y), float(intensity.z)};
    return srgb_decode_span(p, count, s);
  }
  double b[kMaxModelPlanes];
  basis_values(direction_rti, b);
  const bool display = space == FitSpace::kDisplay;
  BlendInput inputs[kMaxModelPlanes];
  const int n = std::min(int(planes.size()), spec.terms());
  for (int m = 0; m < n; ++m) {
    inputs[m].pixels = planes[m].pixels.data();
    for (int c = 0; c < 3; ++c) inputs[m].weight[c] = float(display ? b[m] : b[m] * intensity[c]);
  }
  const size_t row = size_t(width) * 3;
  const size_t begin = size_t(row_begin) * row, end = size_t(row_end) * row;
  blend_span(inputs, n, begin, end, out);
  float* p = out + begin;
  const size_t count = end - begin;
  if (display) {
    const float s[3] = {float(intensity.x), float(intensity.y), float(intensity.z)};
    srgb_decode_span(p, count, s);
  } else {
    for (size_t j = 0; j < count; ++j) p[j] = p[j] > 0.0f ? p[j] : 0.0f;  // also NaN -> 0
  }
}

void FittedModel::basis_values(const glm::dvec3& direction_rti, double* out) const {
  if (spec.basis == ModelSpec::Basis::kNeural) return;  // no linear basis
  if (spec.basis != ModelSpec::Basis::kKernel)
    return lightfield::basis_values(spec, direction_rti, out);
  // read_model_exr and the kernel method see to the sizes: t, n <= kMaxModelPlanes.
  const int t = spec.terms(), n = int(kernel.directions.size());
  const double len = glm::length(direction_rti);
  const glm::dvec3 l = len > 0 && std::isfinite(len) ? direction_rti / len : glm::dvec3(0, 0, 1);
  double phi[kMaxModelPlanes];
  const double inv = 1.0 / (2 * kernel.width * kernel.width);
  for (int j = 0; j < n; ++j) {
    const glm::dvec3 r = l - kernel.directions[size_t(j)];
    phi[j] = std::exp(-glm::dot(r, r) * inv);
  }
  for (int m = 0; m < t; ++m) {
    const double* row = &kernel.projection[size_t(m) * n];
    double v = kernel.offset[size_t(m)];
    for (int j = 0; j < n; ++j) v += row[j] * phi[j];
    out[m] = std::isfinite(v) ? v : 0.0;
  }
}

size_t FittedModel::bytes() const {
  size_t b = neural.codes.size() + (neural.code_scale.size() + neural.code_bias.size()) * 4;
  for (const NeuralLayer& l : neural.decoder) b += (l.weights.size() + l.bias.size()) * 4;
  for (const NeuralLayer& l : neural.student) b += (l.weights.size() + l.bias.size()) * 4;
  for (const HalfImage& p : planes) b += p.bytes();
  return b;
}

void FittedModel::evaluate(const glm::dvec3& direction_rti, const glm::dvec3& intensity,
                           Image* out) const {
  if (out->width != width || out->height != height || out->channels != 3)
    *out = Image(width, height, 3);
  tbb::parallel_for(tbb::blocked_range<int>(0, height, 8), [&](auto r) {
    evaluate_rows(direction_rti, intensity, r.begin(), r.end(), out->pixels.data());
  });
}

Status FitOptions::check() const {
  if (spec.basis == ModelSpec::Basis::kKernel)
    return Error{"method: " + spec.name() +
                 " is built by the kernel method (a model file from vlight export --model), not "
                 "fitted by least squares"};
  if (spec.basis == ModelSpec::Basis::kHsh && (spec.order < 2 || spec.order > 4))
    return Error{"method: the HSH order must be 2, 3 or 4"};
  return {};
}

namespace {

// The pseudo-inverse P = (A^T A)^-1 A^T of the design matrix A (lights x terms), row-major
// terms x lights, and (A^T A)^-1. Fails when A^T A is (numerically) singular.
Status pseudo_inverse(const ModelSpec& spec, const std::vector<glm::dvec3>& dirs,
                      std::vector<double>* P, std::vector<double>* normal_inverse) {
  const int n = int(dirs.size()), t = spec.terms();
  cv::Mat A(n, t, CV_64F);
  for (int i = 0; i < n; ++i) basis_values(spec, dirs[i], A.ptr<double>(i));
  cv::Mat G = A.t() * A;
  cv::Mat w;
  cv::SVD::compute(G, w, cv::SVD::NO_UV);
  double wmax = 0, wmin = 0;
  cv::minMaxLoc(w, &wmin, &wmax);
  if (!(wmax > 0) || wmin < 1e-10 * wmax)
    return Error{"the " + std::to_string(n) + " light directions do not determine the " +
                 std::to_string(t) + " terms of " + spec.name() +
                 " (too few or too similar directions)"};
  cv::Mat Gi;
  cv::invert(G, Gi, cv::DECOMP_SVD);
  cv::Mat Pm = Gi * A.t();
  P->assign(Pm.ptr<double>(0), Pm.ptr<double>(0) + size_t(t) * n);
  normal_inverse->assign(Gi.ptr<double>(0), Gi.ptr<double>(0) + size_t(t) * t);
  return {};
}

// Light `image`'s values in the fit space after scaling, for elements [begin, end).
void to_fit_space(const HalfImage& image, const glm::dvec3& scale, FitSpace space, size_t begin,
                  size_t end, float* out) {
  const HalfTables& tables = half_tables();
  const uint16_t* h = image.pixels.data();
  const bool unit = scale.x == 1.0 && scale.y == 1.0 && scale.z == 1.0;
  if (space == FitSpace::kLinear || unit) {
    const float* lut = space == FitSpace::kLinear ? tables.linear.data() : tables.display.data();
    if (unit) {
      for (size_t j = begin; j < end; ++j) out[j - begin] = lut[h[j]];
    } else {
      const float s[3] = {float(scale.x), float(scale.y), float(scale.z)};
      for (size_t j = begin; j < end; ++j) out[j - begin] = lut[h[j]] * s[j % 3];
    }
    return;
  }
  const float s[3] = {float(scale.x), float(scale.y), float(scale.z)};
  for (size_t j = begin; j < end; ++j) out[j - begin] = srgb_encode(tables.linear[h[j]] * s[j % 3]);
}

}  // namespace

namespace {

// The images of the input's lights `lights[0 .. count)` (indices into the FitInput), valid
// while `fold` runs.
using ChunkSource = std::function<Status(const int* lights, int count,
                                         const std::function<void(const HalfImage* const*)>& fold)>;

// The least-squares fit of `input`'s lights (their images not read here: `source` gives them
// in chunks of `chunk` lights, width x height each). One chunk: every image's band is read once
// and folded into all the terms' sums, which stay in cache (terms x band floats). More: the
// sums are float planes, added to chunk by chunk.
Expected<FittedModel> fit_in_chunks(const FitInput& input, const FitOptions& options, int width,
                                    int height, int chunk, const ChunkSource& source) {
  if (Status s = options.check(); !s) return s.error();
  const int n_all = int(input.directions_rti.size());
  if (n_all == 0) return Error{"no images to fit"};
  if (int(input.scales.size()) != n_all)
    return Error{"fit input: one direction and one scale per image are needed"};
  std::vector<bool> excluded(n_all, false);
  for (int e : options.exclude)
    if (e >= 0 && e < n_all) excluded[e] = true;
  std::vector<int> used;
  for (int i = 0; i < n_all; ++i)
    if (!excluded[i]) used.push_back(i);
  const ModelSpec& spec = options.spec;
  const int t = spec.terms();
  if (int(used.size()) < t)
    return Error{spec.name() + " needs at least " + std::to_string(t) + " lights, the fit has " +
                 std::to_string(used.size())};
  std::vector<glm::dvec3> dirs;
  for (int i : used) {
    const glm::dvec3 d = input.directions_rti[i];
    if (!(glm::length(d) > 0) || !std::isfinite(glm::length(d)))
      return Error{"fit input: light " + std::to_string(i) + " has no direction"};
    dirs.push_back(glm::normalize(d));
  }
  FittedModel model;
  model.spec = spec;
  model.space = options.space;
  model.width = width;
  model.height = height;
  model.fit_directions = dirs;
  std::vector<double> P;
  if (Status s = pseudo_inverse(spec, dirs, &P, &model.normal_inverse); !s) return s.error();
  const int n = int(used.size());
  chunk = std::clamp(chunk, 1, n);
  const bool chunked = chunk < n;
  std::vector<float> Pf(P.begin(), P.end());
  model.planes.resize(t);
  const size_t row = size_t(width) * 3, total = row * size_t(height);
  for (HalfImage& p : model.planes) {
    p.width = width;
    p.height = height;
    p.channels = 3;
    p.pixels.resize(total);
  }
  std::vector<float> planes_sum(chunked ? size_t(t) * total : 0, 0.0f);

  const int band_rows = std::max(1, int(4096 / row) + 1);
  struct Scratch {
    std::vector<float> values, sums;
  };
  tbb::enumerable_thread_specific<Scratch> scratch;
  Progress progress("fit " + spec.name(), height * ((n + chunk - 1) / chunk), options.progress);
  for (int k0 = 0; k0 < n; k0 += chunk) {
    const int k1 = std::min(n, k0 + chunk);
    const bool last = k1 == n;
    std::string bad;  // an image of another size
    Status read = source(used.data() + k0, k1 - k0, [&](const HalfImage* const* images) {
      for (int k = k0; k < k1 && bad.empty(); ++k) {
        const HalfImage& im = *images[k - k0];
        if (im.width != width || im.height != height || im.channels != 3 ||
            im.pixels.size() != total)
          bad = "fit input: image " + std::to_string(used[k]) + " is not RGB of the first's size";
      }
      if (!bad.empty()) return;
      tbb::parallel_for(
          tbb::blocked_range<int>(0, height, band_rows),
          [&](auto r) {
            Scratch& s = scratch.local();
            const size_t begin = size_t(r.begin()) * row, end = size_t(r.end()) * row;
            const size_t count = end - begin;
            s.values.resize(count);
            if (!chunked) s.sums.assign(count * t, 0.0f);
            auto sums = [&](int m) {
              return chunked ? planes_sum.data() + size_t(m) * total + begin
                             : s.sums.data() + size_t(m) * count;
            };
            for (int k = k0; k < k1; ++k) {
              const int i = used[k];
              to_fit_space(*images[k - k0], input.scales[i], options.space, begin, end,
                           s.values.data());
              const float* v = s.values.data();
              for (int m = 0; m < t; ++m) {
                const float w = Pf[size_t(m) * n + k];
                float* sum = sums(m);
                for (size_t j = 0; j < count; ++j) sum[j] += w * v[j];
              }
            }
            if (last)
              for (int m = 0; m < t; ++m) {
                const float* sum = sums(m);
                uint16_t* dst = model.planes[m].pixels.data() + begin;
                // Finite and within the half range (a sum beyond it would become infinity).
                for (size_t j = 0; j < count; ++j)
                  dst[j] = float_to_half(
                      std::isfinite(sum[j]) ? std::clamp(sum[j], -65504.0f, 65504.0f) : 0.0f);
              }
            progress.advance(r.end() - r.begin());
          },
          tbb::simple_partitioner());  // bands of band_rows rows exactly: the sums stay small
    });
    if (!read) return read.error();
    if (!bad.empty()) return Error{bad};
  }
  progress.finish();
  return model;
}

}  // namespace

Expected<FittedModel> fit_model(const FitInput& input, const FitOptions& options) {
  const int n_all = int(input.images.size());
  if (n_all == 0) return Error{"no images to fit"};
  if (int(input.directions_rti.size()) != n_all || int(input.scales.size()) != n_all)
    return Error{"fit input: one direction and one scale per image are needed"};
  const HalfImage* first = nullptr;  // the first fitted image gives the size
  for (int i = 0; i < n_all && !first; ++i)
    if (std::find(options.exclude.begin(), options.exclude.end(), i) == options.exclude.end())
      first = input.images[i];
  auto source = [&](const int* lights, int count,
                    const std::function<void(const HalfImage* const*)>& fold) -> Status {
    std::vector<const HalfImage*> images;
    for (int k = 0; k < count; ++k) {
      const HalfImage* im = input.images[size_t(lights[k])];
      if (!im) return Error{"fit input: image " + std::to_string(lights[k]) + " is missing"};
      images.push_back(im);
    }
    fold(images.data());
    return {};
  };
  return fit_in_chunks(input, options, first ? first->width : 0, first ? first->height : 0, n_all,
                       source);
}

Expected<FittedModel> fit_package_lights(const Package& package, const std::vector<int>& lights,
                                         const FitOptions& options) {
  auto all = fit_geometry(package);
  if (!all) return all.error();
  FitInput in;
  for (int i : lights) {
    if (i < 0 || i >= package.size())
      return Error{package.path().string() + ": the fit has no light " + std::to_string(i)};
    in.directions_rti.push_back(all->directions_rti[size_t(i)]);
    in.scales.push_back(all->scales[size_t(i)]);
  }
  // Within a budget the images do not fit in, chunks of half of it (at least one image; what
  // is cached already stays until trimmed at a chunk's end), when the float sums (2 x terms
  // images' worth) cost less than holding the images; otherwise every image at once.
  size_t fitted = 0;
  for (int k = 0; k < int(lights.size()); ++k)
    fitted += std::find(options.exclude.begin(), options.exclude.end(), k) == options.exclude.end();
  const uint64_t budget = package.cache_budget(),
                 image = std::max<uint64_t>(1, package.image_bytes());
  const bool stream =
      budget > 0 && fitted * image > budget && 2 * uint64_t(options.spec.terms()) < fitted;
  const uint64_t every = std::max<uint64_t>(fitted, 1);
  const int chunk = int(stream ? std::clamp<uint64_t>(budget / 2 / image, 1, every) : every);
  const Camera& cam = package.manifest().camera;
  std::string load_failed;
  auto model = fit_in_chunks(
      in, options, cam.width, cam.height, chunk,
      [&](const int* chosen, int count,
          const std::function<void(const HalfImage* const*)>& fold) -> Status {
        const Package::FrameScope scope(package);  // the chunk's images stay while folded in
        std::vector<const HalfImage*> images;
        for (int k = 0; k < count; ++k) {
          auto img = package.image(lights[size_t(chosen[k])]);
          if (!img) {
            load_failed = img.message();  // names the file already
            return img.error();
          }
          images.push_back(*img);
        }
        fold(images.data());
        return {};
      });
  if (!model)
    return Error{!load_failed.empty() ? load_failed
                                      : package.path().string() + ": " + model.message()};
  model->source = package.path().string();
  return model;
}

Expected<FitInput> fit_geometry(const Package& package) {
  const Manifest& m = package.manifest();
  FitInput in;
  for (int i = 0; i < package.size(); ++i) {
    const LightSample& s = m.lights[i];
    const glm::dvec3 rig =
        m.domain.kind == DomainKind::kPlanar ? s.position - m.domain.object_center : s.direction;
    in.directions_rti.push_back(rig_to_rti_direction(rig));
    glm::dvec3 scale;
    for (int c = 0; c < 3; ++c) {
      const double captured = s.intensity[c] * s.exposure;
      scale[c] = captured > 0 ? 1.0 / captured : 0.0;
    }
    in.scales.push_back(scale);
  }
  if (in.directions_rti.empty()) return Error{package.path().string() + ": no lights to fit"};
  return in;
}

Expected<FitInput> fit_input(const Package& package, const std::vector<int>& exclude) {
  auto in = fit_geometry(package);
  if (!in) return in.error();
  for (int i = 0; i < package.size(); ++i) {
    if (std::find(exclude.begin(), exclude.end(), i) != exclude.end()) {
      in->images.push_back(nullptr);
    } else {
      auto img = package.image(i);
      if (!img) return img.error();
      in->images.push_back(*img);
    }
  }
  // Excluded images are never read: point them at a loaded one so the input stays rectangular.
  const HalfImage* any = nullptr;
  for (const HalfImage* p : in->images)
    if (p) any = p;
  for (const HalfImage*& p : in->images)
    if (!p) p = any;
  if (!any) return Error{package.path().string() + ": no lights left to fit"};
  return in;
}

Expected<FittedModel> fit_model(const Package& package, const FitOptions& options) {
  std::vector<int> lights(size_t(package.size()));
  for (int i = 0; i < package.size(); ++i) lights[size_t(i)] = i;
  return fit_package_lights(package, lights, options);
}

Expected<Image> predict_left_out(const FittedModel& model, const Package& package, int index) {
  if (index < 0 || index >= package.size())
    return Error{"leave-one-out: no light " + std::to_string(index)};
  const int t = model.spec.terms();
  if (int(model.fit_directions.size()) != package.size() ||
      int(model.normal_inverse.size()) != t * t)
    return Error{"leave-one-out: the model is not a fit of all of this package's lights"};
  auto in = fit_geometry(package);  // the one photograph needed, not every image
  if (!in) return in.error();
  const Package::FrameScope scope(package);  // it stays while it is used
  auto photo = package.image(index);
  if (!photo) return photo.error();
  const glm::dvec3 dir = model.fit_directions[index];
  double b[kMaxModelTerms];
  basis_values(model.spec, dir, b);
  double h = 0;  // leverage b^T (A^T A)^-1 b
  for (int i = 0; i < t; ++i)
    for (int j = 0; j < t; ++j) h += b[i] * model.normal_inverse[size_t(i) * t + j] * b[j];
  if (!(h < 1 - 1e-9))
    return Error{"leave-one-out: light " + std::to_string(index) + " alone determines the fit"};
  const HalfImage& image = **photo;
  const glm::dvec3 scale = in->scales[index];
  Image out(model.width, model.height, 3);
  // y_fit from the full model (in the fit space), y from the photograph.
  BlendInput inputs[kMaxModelTerms];
  for (int m = 0; m < t; ++m) {
    inputs[m].pixels = model.planes[m].pixels.data();
    inputs[m].weight[0] = inputs[m].weight[1] = inputs[m].weight[2] = float(b[m]);
  }
  const float a = float(1.0 / (1.0 - h)), hf = float(h);
  const bool display = model.space == FitSpace::kDisplay;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, out.size() / 3, 4096), [&](auto r) {
    const size_t begin = r.begin() * 3, end = r.end() * 3;
    blend_span(inputs, t, begin, end, out.pixels.data());
    std::vector<float> y(end - begin);
    to_fit_space(image, scale, model.space, begin, end, y.data());
    for (size_t j = begin; j < end; ++j) {
      const float fit = out.pixels[j], obs = y[j - begin];
      float v = (fit - hf * obs) * a;  // = obs - (obs - fit) / (1 - h)
      v = display ? srgb_decode(v) : std::max(v, 0.0f);
      const double s = scale[int(j % 3)];
      out.pixels[j] = s > 0 && std::isfinite(v) ? float(v / s) : 0.0f;
    }
  });
  return out;
}

// ---- the model file ----

namespace {
std::string channel_name(int term, int c) {
  char buf[16];
  std::snprintf(buf, sizeof(buf), "c%02d.%c", term, "RGB"[c]);
  return buf;
}

std::string kernel_json(const KernelBasis& k, int terms) {
  nlohmann::json j = {{"width", k.width}, {"lambda", k.lambda}};
  nlohmann::json dirs = nlohmann::json::array(), proj = nlohmann::json::array();
  for (const glm::dvec3& d : k.directions) dirs.push_back({d.x, d.y, d.z});
  const size_t n = k.directions.size();
  for (int m = 0; m < terms; ++m)
    proj.push_back(std::vector<double>(k.projection.begin() + ptrdiff_t(m * n),
                                       k.projection.begin() + ptrdiff_t((m + 1) * n)));
  j["directions"] = dirs;
  j["projection"] = proj;
  j["offset"] = k.offset;
  return j.dump();
}

// vlight:kernel of a model with `terms` terms; errors name the field.
Expected<KernelBasis> parse_kernel_json(const std::string& text, int terms) {
  const nlohmann::json j = nlohmann::json::parse(text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return Error{"not a JSON object"};
  auto number = [&](const nlohmann::json& v, double* out) {
    if (!v.is_number()) return false;
    *out = v.get<double>();
    return std::isfinite(*out);
  };
  KernelBasis k;
  if (!j.contains("width") || !number(j["width"], &k.width) || !(k.width > 0))
    return Error{"width: a positive number is needed"};
  if (!j.contains("lambda") || !number(j["lambda"], &k.lambda) || k.lambda < 0)
    return Error{"lambda: a number >= 0 is needed"};
  if (!j.contains("directions") || !j["directions"].is_array() || j["directions"].empty() ||
      j["directions"].size() > size_t(kMaxModelPlanes))
    return Error{"directions: 1 to " + std::to_string(kMaxModelPlanes) + " directions are needed"};
  for (size_t i = 0; i < j["directions"].size(); ++i) {
    const nlohmann::json& d = j["directions"][i];
    glm::dvec3 v;
    if (!d.is_array() || d.size() != 3 || !number(d[0], &v.x) || !number(d[1], &v.y) ||
        !number(d[2], &v.z) || !(std::abs(glm::length(v) - 1.0) < 1e-6))
      return Error{"directions[" + std::to_string(i) + "]: a unit vector [x, y, z] is needed"};
    k.directions.push_back(v);
  }
  const size_t n = k.directions.size();
  if (!j.contains("projection") || !j["projection"].is_array() ||
      j["projection"].size() != size_t(terms))
    return Error{"projection: " + std::to_string(terms) + " rows are needed"};
  for (int m = 0; m < terms; ++m) {
    const nlohmann::json& row = j["projection"][size_t(m)];
    if (!row.is_array() || row.size() != n)
      return Error{"projection[" + std::to_string(m) + "]: " + std::to_string(n) +
                   " numbers are needed"};
    for (size_t i = 0; i < n; ++i) {
      double v = 0;
      if (!number(row[i], &v))
        return Error{"projection[" + std::to_string(m) + "][" + std::to_string(i) +
                     "]: not a finite number"};
      k.projection.push_back(v);
    }
  }
  if (!j.contains("offset") || !j["offset"].is_array() || j["offset"].size() != size_t(terms))
    return Error{"offset: " + std::to_string(terms) + " numbers are needed"};
  for (int m = 0; m < terms; ++m) {
    double v = 0;
    if (!number(j["offset"][size_t(m)], &v))
      return Error{"offset[" + std::to_string(m) + "]: not a finite number"};
    k.offset.push_back(v);
  }
  return k;
}
}  // namespace

namespace {

std::string code_channel(int j) {
  char name[16];
  std::snprintf(name, sizeof(name), "q%02d", j);
  return name;
}

// Every expected channel is in the file (OpenEXR keeps channels sorted by name, "c100.R"
// before "c11.R": they are read by name, not by position).
Status check_channels(const ExrHeader& h, const std::vector<std::string>& expected,
                      const std::string& f) {
  for (const std::string& e : expected)
    if (std::find(h.channels.begin(), h.channels.end(), e) == h.channels.end())
      return Error{f + ": channels: " + e + " is missing (the file has " + h.channels[0] +
                   (h.channels.size() > 1 ? ", ..." : "") + ")"};
  return {};
}

// Half-float channels of a model file, encoded in memory and written with every write checked
// (write_exr_channels).
Status encode_exr(const fs::path& file, int width, int height,
                  const std::vector<std::string>& names,
                  const std::map<std::string, std::string>& strings, const uint16_t* data) {
  return write_exr_channels(file, width, height, names, ExrType::kHalf, data, ExrType::kHalf,
                            strings);
}

Status write_neural_exr(const fs::path& file, const FittedModel& model) {
  const NeuralNet& net = model.neural;
  const size_t pixels = size_t(model.width) * model.height;
  if (model.width <= 0 || model.height <= 0) return Error{file.string() + ": the model is empty"};
  if (std::string p = net.problem(pixels); !p.empty())
    return Error{file.string() + ": vlight:neural: " + p};
  const int k = net.code_size;
  std::vector<std::string> names;
  for (int j = 0; j < k; ++j) names.push_back(code_channel(j));
  const std::map<std::string, std::string> strings = {
      {"vlight:model", "neural"},  // the file: the decoder and its student, if any
      {"vlight:fit_space", to_string(model.space)},
      {"vlight:direction_frame", "rti: x right, y up, z towards the camera"},
      {"vlight:neural", neural_json(net)}};
  std::vector<uint16_t> data(pixels * size_t(k));
  for (size_t e = 0; e < data.size(); ++e) data[e] = float_to_half(float(net.codes[e]));
  return encode_exr(file, model.width, model.height, names, strings, data.data());
}

}  // namespace

Status write_model_exr(const fs::path& file, const FittedModel& model) {
  if (model.spec.basis == ModelSpec::Basis::kNeural) return write_neural_exr(file, model);
  const int t = model.spec.terms();
  if (int(model.planes.size()) != t || model.width <= 0 || model.height <= 0)
    return Error{file.string() + ": the model is empty"};
  std::vector<std::string> names;
  for (int m = 0; m < t; ++m)
    for (int c = 0; c < 3; ++c) names.push_back(channel_name(m, c));
  std::map<std::string, std::string> strings = {
      {"vlight:model", model.spec.name()},
      {"vlight:fit_space", to_string(model.space)},
      {"vlight:direction_frame", "rti: x right, y up, z towards the camera"}};
  if (model.spec.basis == ModelSpec::Basis::kKernel) {
    const size_t n = model.kernel.directions.size();
    if (n == 0 || model.kernel.projection.size() != size_t(t) * n ||
        model.kernel.offset.size() != size_t(t))
      return Error{file.string() + ": the kernel model has no basis"};
    strings["vlight:kernel"] = kernel_json(model.kernel, t);
  }
  std::vector<uint16_t> data(size_t(model.width) * model.height * 3 * t);
  const size_t pixels = size_t(model.width) * model.height;
  tbb::parallel_for(size_t(0), pixels, size_t(4096), [&](size_t p0) {
    const size_t p1 = std::min(pixels, p0 + 4096);
    for (size_t p = p0; p < p1; ++p)
      for (int m = 0; m < t; ++m)
        for (int c = 0; c < 3; ++c) data[(p * t + m) * 3 + c] = model.planes[m].pixels[p * 3 + c];
  });
  return encode_exr(file, model.width, model.height, names, strings, data.data());
}

Status use_student(FittedModel* model) {
  if (model->spec.basis != ModelSpec::Basis::kNeural)
    return Error{model->source + ": neural-student: not a neural model (" + model->spec.name() +
                 ")"};
  if (model->neural.student.empty())
    return Error{model->source +
                 ": neural-student: the model has no student (train it with --student-hidden)"};
  model->spec.order = 1;
  return {};
}

bool is_model_exr(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec) || !is_exr_file(file)) return false;
  auto h = read_exr_header(file);
  return h && h->strings.count("vlight:model") && !h->strings.at("vlight:model").empty();
}

Expected<FittedModel> read_model_exr(const fs::path& file) {
  const std::string f = file.string();
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return Error{f + ": no such file"};
  // OpenEXR's magic number first: anything else is not a model.
  if (!is_exr_file(file))
    return Error{f + ": not a model file (a PTM_1.2 .ptm, an #HSH1.2 .rti or a vlight model EXR)"};
  // Read whole (a model is read once, at start-up): compressed planes, at most 64 GiB.
  constexpr int64_t kMaxModelFileBytes = int64_t(1) << 36;
  auto text = read_text_file(file, kMaxModelFileBytes);
  if (!text) return text.error();
  const std::string& bytes = *text;
  auto header = decode_exr_header(f, bytes.data(), bytes.size());
  if (!header) return header.error();
  auto attribute = [&](const char* key) {
    auto it = header->strings.find(key);
    return it == header->strings.end() ? std::string() : it->second;
  };
  FittedModel model;
  model.source = f;
  auto ms = parse_model_spec(attribute("vlight:model"));
  if (!ms)
    return Error{f + ": vlight:model: " +
                 (attribute("vlight:model").empty()
                      ? std::string("missing (not a vlight model file)")
                      : ms.message())};
  model.spec = *ms;
  auto space = parse_fit_space(attribute("vlight:fit_space"));
  if (!space) return Error{f + ": vlight:fit_space: " + space.message()};
  model.space = *space;
  const int t = model.spec.terms();
  const int channels = int(header->channels.size());
  if (int64_t(header->width) * header->height > kMaxImagePixels)
    return Error{f + ": declared size " + std::to_string(header->width) + "x" +
                 std::to_string(header->height) + " is out of range"};
  if (model.spec.basis == ModelSpec::Basis::kNeural) {
    if (model.spec.order != 0)
      return Error{f +
                   ": vlight:model: a neural model file says \"neural\" (its student is in "
                   "vlight:neural)"};
    auto net = parse_neural_json(attribute("vlight:neural"));
    if (!net) return Error{f + ": vlight:neural: " + net.message()};
    const int k = net->code_size;
    if (channels != k)
      return Error{f + ": channels: the neural model's " + std::to_string(k) +
                   " codes need as many, the file has " + std::to_string(channels)};
    if (model.space != FitSpace::kDisplay)
      return Error{f + ": vlight:fit_space: a neural model is trained on display values"};
    std::vector<std::string> names;
    for (int j = 0; j < k; ++j) names.push_back(code_channel(j));
    if (Status s = check_channels(*header, names, f); !s) return s.error();
    model.width = header->width;
    model.height = header->height;
    const size_t pixels = size_t(model.width) * model.height;
    std::vector<float> data(pixels * size_t(k));
    if (Status s = decode_exr_pixels(f, bytes.data(), bytes.size(), *header, names, ExrType::kFloat,
                                     data.data());
        !s)
      return s.error();
    net->codes.resize(data.size());
    for (size_t p = 0; p < pixels; ++p)
      for (int j = 0; j < k; ++j) {
        const float v = data[p * size_t(k) + size_t(j)];
        if (!(v >= 0.0f && v <= 255.0f && v == std::floor(v)))
          return Error{f + ": " + code_channel(j) + ": pixel " + std::to_string(p) +
                       " is not an 8-bit code (0 to 255)"};
        net->codes[p * size_t(k) + size_t(j)] = uint8_t(v);
      }
    model.neural = std::move(*net);
    return model;
  }
  if (channels != 3 * t)
    return Error{f + ": channels: " + model.spec.name() + " needs " + std::to_string(3 * t) +
                 ", the file has " + std::to_string(channels)};
  std::vector<std::string> names;
  for (int m = 0; m < t; ++m)
    for (int c = 0; c < 3; ++c) names.push_back(channel_name(m, c));
  if (Status s = check_channels(*header, names, f); !s) return s.error();
  if (model.spec.basis == ModelSpec::Basis::kKernel) {
    auto k = parse_kernel_json(attribute("vlight:kernel"), t);
    if (!k) return Error{f + ": vlight:kernel: " + k.message()};
    model.kernel = std::move(*k);
  }
  model.width = header->width;
  model.height = header->height;
  const size_t pixels = size_t(model.width) * model.height;
  std::vector<uint16_t> data(pixels * 3 * t);
  if (Status s = decode_exr_pixels(f, bytes.data(), bytes.size(), *header, names, ExrType::kHalf,
                                   data.data());
      !s)
    return s.error();
  model.planes.resize(t);
  for (HalfImage& p : model.planes) {
    p.width = model.width;
    p.height = model.height;
    p.channels = 3;
    p.pixels.resize(pixels * 3);
  }
  for (size_t p = 0; p < pixels; ++p)
    for (int m = 0; m < t; ++m)
      for (int c = 0; c < 3; ++c) {
        uint16_t h = data[(p * t + m) * 3 + c];
        if ((h & 0x7c00) == 0x7c00) h = 0;  // inf / NaN: no term
        model.planes[m].pixels[p * 3 + c] = h;
      }
  return model;
}

}  // namespace vlight::lightfield
