#include "vlight/lightfield/compositor.h"

#include <OpenColorIO/OpenColorIO.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <type_traits>

#include "cpu_features.h"

namespace OCIO = OCIO_NAMESPACE;

namespace vlight::lightfield {

namespace {

// Eq. 1 for one value: (1 - t) m s + t a, 0 where not finite.
inline float eq1(float s, float m, float a, float t) {
  const float v = (1.0f - t) * m * s + t * a;
  return std::isfinite(v) ? v : 0.0f;
}

template <class Ambient>
void composite_portable(const float* S, const float* M, const float* K, const Ambient* A, float t,
                        size_t begin, size_t end, float* out) {
  const float* table = detail::half_to_float_table();
  for (size_t p = begin; p < end; ++p) {
    const float m = (M ? M[p] : 1.0f) * (K ? K[p] : 1.0f);
    for (int c = 0; c < 3; ++c) {
      float a = 0.0f;
      if constexpr (std::is_same_v<Ambient, uint16_t>) a = A ? table[A[3 * p + c]] : 0.0f;
      else a = A ? A[3 * p + c] : 0.0f;
      out[3 * p + c] = eq1(S[3 * p + c], m, a, t);
    }
  }
}

#if VLIGHT_X86_SIMD
// 0 where v is NaN or infinite.
__attribute__((target("avx2"))) inline __m256 finite(__m256 v, __m256 sign, __m256 inf) {
  return _mm256_and_ps(v, _mm256_cmp_ps(_mm256_andnot_ps(sign, v), inf, _CMP_LT_OQ));
}

// 8 pixels = 24 values per step; M and K are expanded to the RGB pattern with permutes.
__attribute__((target("avx2,f16c,fma"))) void composite_avx2(const float* S, const float* M,
                                                             const float* K, const uint16_t* A,
                                                             float t, size_t pixels, float* out) {
  const __m256 tv = _mm256_set1_ps(t), sv = _mm256_set1_ps(1.0f - t);
  const __m256 inf = _mm256_set1_ps(INFINITY), sign = _mm256_set1_ps(-0.0f);
  const __m256i i0 = _mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2);
  const __m256i i1 = _mm256_setr_epi32(2, 3, 3, 3, 4, 4, 4, 5);
  const __m256i i2 = _mm256_setr_epi32(5, 5, 6, 6, 6, 7, 7, 7);
  size_t p = 0;
  for (; p + 8 <= pixels; p += 8) {
    const float* s = S + 3 * p;
    __m256 v0 = _mm256_mul_ps(sv, _mm256_loadu_ps(s)), v1 = _mm256_mul_ps(sv, _mm256_loadu_ps(s + 8)),
           v2 = _mm256_mul_ps(sv, _mm256_loadu_ps(s + 16));
    if (M || K) {
      __m256 m = M ? _mm256_loadu_ps(M + p) : _mm256_set1_ps(1.0f);
      if (K) m = _mm256_mul_ps(m, _mm256_loadu_ps(K + p));
      v0 = _mm256_mul_ps(v0, _mm256_permutevar8x32_ps(m, i0));
      v1 = _mm256_mul_ps(v1, _mm256_permutevar8x32_ps(m, i1));
      v2 = _mm256_mul_ps(v2, _mm256_permutevar8x32_ps(m, i2));
    }
    if (A) {
      const __m128i* a = reinterpret_cast<const __m128i*>(A + 3 * p);
      v0 = _mm256_fmadd_ps(tv, _mm256_cvtph_ps(_mm_loadu_si128(a)), v0);
      v1 = _mm256_fmadd_ps(tv, _mm256_cvtph_ps(_mm_loadu_si128(a + 1)), v1);
      v2 = _mm256_fmadd_ps(tv, _mm256_cvtph_ps(_mm_loadu_si128(a + 2)), v2);
    }
    float* o = out + 3 * p;
    _mm256_storeu_ps(o, finite(v0, sign, inf));
    _mm256_storeu_ps(o + 8, finite(v1, sign, inf));
    _mm256_storeu_ps(o + 16, finite(v2, sign, inf));
  }
  composite_portable(S, M, K, A, t, p, pixels, out);
}
#endif

}  // namespace

void composite_span(const float* S, const float* M, const float* K, const uint16_t* A, float t,
                    size_t pixels, float* out) {
#if VLIGHT_X86_SIMD
  if (detail::have_avx2_fma_f16c()) return composite_avx2(S, M, K, A, t, pixels, out);
#endif
  composite_portable(S, M, K, A, t, 0, pixels, out);
}

void composite_span(const float* S, const float* M, const float* K, const float* A, float t,
                    size_t pixels, float* out) {
  composite_portable(S, M, K, A, t, 0, pixels, out);
}

void composite(const Layers& L, double t, float* out) {
  const size_t n = size_t(L.width) * L.height;
  const float ft = float(std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 0.0);
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1 << 14), [&](auto r) {
    const size_t p = r.begin(), count = r.end() - r.begin();
    composite_span(L.S + 3 * p, L.M ? L.M + p : nullptr, L.K ? L.K + p : nullptr,
                   L.A ? L.A + 3 * p : nullptr, ft, count, out + 3 * p);
  });
}

float shadow_factor(float l, float t1, float t2, float m0) {
  if (!(l >= t1)) return m0;  // also NaN brightness: treated as dark
  if (l >= t2) return 1.0f;
  return m0 + (1.0f - m0) * (l - t1) / (t2 - t1);
}

void shadow_image(const float* brightness, size_t count, float t1, float t2, float m0, float* out) {
  tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 1 << 15), [&](auto r) {
    for (size_t i = r.begin(); i < r.end(); ++i) out[i] = shadow_factor(brightness[i], t1, t2, m0);
  });
}

struct DisplayTransform::Impl {
  OCIO::ConstCPUProcessorRcPtr cpu;
  std::string description;
  // Per channel: 8-bit output for every half-float input bit pattern, R then G then B tables
  // (empty when the transform mixes channels). NaN maps to 0, as in apply(); unlike apply(),
  // +infinity saturates (the blend's output is always finite: only overflow would reach it).
  std::vector<uint8_t> table;

  void build_table() {
    constexpr int kHalves = 1 << 16;
    std::vector<float> rgb(size_t(kHalves) * 3);
    for (int h = 0; h < kHalves; ++h) {
      const float v = half_to_float(uint16_t(h));
      // Floats past the half range convert to infinity: they saturate, as apply() clamps them.
      const float x = std::isnan(v) ? 0.0f : std::clamp(v, -65504.0f, 65504.0f);
      rgb[3 * h] = rgb[3 * h + 1] = rgb[3 * h + 2] = x;
    }
    OCIO::PackedImageDesc desc(rgb.data(), kHalves, 1, 3);
    cpu->apply(desc);
    table.resize(size_t(kHalves) * 3);
    for (int c = 0; c < 3; ++c)
      for (int h = 0; h < kHalves; ++h) {
        const float v = rgb[3 * h + c];
        table[size_t(c) * kHalves + h] =
            std::isfinite(v) ? uint8_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)) : 0;
      }
  }
};

namespace {

#if VLIGHT_X86_SIMD
// One row of interleaved RGB floats to RGBA8 through the per-channel tables.
__attribute__((target("avx2,f16c"))) void rgba8_row_f16c(const float* in, int width,
                                                         const uint8_t* table, uint8_t* out) {
  const uint8_t* tr = table;
  const uint8_t* tg = table + (1 << 16);
  const uint8_t* tb = table + 2 * (1 << 16);
  alignas(32) uint16_t h[24];
  int x = 0;
  for (; x + 8 <= width; x += 8) {  // 8 pixels = 24 floats = 3 conversions
    for (int j = 0; j < 3; ++j) {
      const __m128i v = _mm256_cvtps_ph(_mm256_loadu_ps(in + 3 * x + 8 * j), _MM_FROUND_TO_NEAREST_INT);
      _mm_store_si128(reinterpret_cast<__m128i*>(h + 8 * j), v);
    }
    for (int p = 0; p < 8; ++p) {
      uint8_t* o = out + 4 * (x + p);
      o[0] = tr[h[3 * p]];
      o[1] = tg[h[3 * p + 1]];
      o[2] = tb[h[3 * p + 2]];
      o[3] = 255;
    }
  }
  for (; x < width; ++x) {
    uint8_t* o = out + 4 * x;
    o[0] = tr[float_to_half(in[3 * x])];
    o[1] = tg[float_to_half(in[3 * x + 1])];
    o[2] = tb[float_to_half(in[3 * x + 2])];
    o[3] = 255;
  }
}

#endif

void rgba8_row_portable(const float* in, int width, const uint8_t* table, uint8_t* out) {
  for (int x = 0; x < width; ++x) {
    for (int c = 0; c < 3; ++c) out[4 * x + c] = table[size_t(c) << 16 | float_to_half(in[3 * x + c])];
    out[4 * x + 3] = 255;
  }
}

}  // namespace

DisplayTransform::DisplayTransform(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
DisplayTransform::DisplayTransform(DisplayTransform&&) noexcept = default;
DisplayTransform& DisplayTransform::operator=(DisplayTransform&&) noexcept = default;
DisplayTransform::~DisplayTransform() = default;

Expected<DisplayTransform> DisplayTransform::create() {
  auto impl = std::make_unique<Impl>();
  const char* env = std::getenv("OCIO");
  try {
    OCIO::ConstProcessorRcPtr proc;
    if (env && *env) {
      OCIO::ConstConfigRcPtr config = OCIO::Config::CreateFromEnv();
      const char* display = config->getDefaultDisplay();
      const char* view = config->getDefaultView(display);
      auto dvt = OCIO::DisplayViewTransform::Create();
      dvt->setSrc(OCIO::ROLE_SCENE_LINEAR);
      dvt->setDisplay(display);
      dvt->setView(view);
      proc = config->getProcessor(dvt);
      impl->description = std::string("OCIO config ") + env + ": scene_linear -> " + display +
                          " / " + view;
    } else {
      // OCIO 2.1 has no built-in configs: a raw config and the sRGB curve built in code
      // (IEC 61966-2-1: gamma 2.4 with a linear segment, offset 0.055), inverted to encode.
      OCIO::ConstConfigRcPtr config = OCIO::Config::CreateRaw();
      auto srgb = OCIO::ExponentWithLinearTransform::Create();
      srgb->setGamma({2.4, 2.4, 2.4, 1.0});
      srgb->setOffset({0.055, 0.055, 0.055, 0.0});
      srgb->setDirection(OCIO::TRANSFORM_DIR_INVERSE);
      proc = config->getProcessor(srgb);
      impl->description = "built-in: linear Rec.709 -> sRGB (OCIO raw config)";
    }
    impl->cpu = proc->getOptimizedCPUProcessor(OCIO::OPTIMIZATION_DEFAULT);
    if (!proc->hasChannelCrosstalk()) impl->build_table();
  } catch (const OCIO::Exception& e) {
    return Error{std::string(env && *env ? env : "OCIO") + ": " + e.what()};
  }
  return DisplayTransform(std::move(impl));
}

std::string DisplayTransform::description() const { return impl_->description; }

void DisplayTransform::apply(Image& rgb) const {
  for (float& v : rgb.pixels)
    if (!std::isfinite(v)) v = 0.0f;
  const size_t row_values = size_t(rgb.width) * rgb.channels;
  const int rows_per_task = std::max(1, int((1 << 16) / std::max<size_t>(row_values, 1)));
  tbb::parallel_for(tbb::blocked_range<int>(0, rgb.height, rows_per_task), [&](auto r) {
    OCIO::PackedImageDesc desc(rgb.row(r.begin()), rgb.width, r.end() - r.begin(), rgb.channels);
    impl_->cpu->apply(desc);
  });
  for (float& v : rgb.pixels) v = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
}

void DisplayTransform::to_srgb8(const Image& linear, std::vector<uint8_t>* out) const {
  Image tmp = linear;
  apply(tmp);
  out->resize(tmp.pixels.size());
  for (size_t i = 0; i < tmp.pixels.size(); ++i)
    (*out)[i] = uint8_t(std::lround(tmp.pixels[i] * 255.0f));
}

bool DisplayTransform::per_channel() const { return !impl_->table.empty(); }

void DisplayTransform::to_rgba8(const Image& linear, uint8_t* out) const {
  const int w = linear.width, h = linear.height;
  if (linear.channels != 3 || w <= 0 || h <= 0) return;
  if (impl_->table.empty()) {  // a transform that mixes channels: OCIO per band of rows
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](auto r) {
      Image band(w, r.end() - r.begin(), 3);
      std::copy(linear.row(r.begin()), linear.row(r.begin()) + band.pixels.size(), band.pixels.begin());
      apply(band);
      for (size_t p = 0; p < size_t(w) * band.height; ++p) {
        uint8_t* o = out + (size_t(r.begin()) * w + p) * 4;
        for (int c = 0; c < 3; ++c) o[c] = uint8_t(std::lround(band.pixels[3 * p + c] * 255.0f));
        o[3] = 255;
      }
    });
    return;
  }
  const bool f16c = detail::have_avx2_fma_f16c();
  const uint8_t* table = impl_->table.data();
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](auto r) {
    for (int y = r.begin(); y < r.end(); ++y) {
      uint8_t* o = out + size_t(y) * w * 4;
#if VLIGHT_X86_SIMD
      if (f16c) {
        rgba8_row_f16c(linear.row(y), w, table, o);
        continue;
      }
#endif
      rgba8_row_portable(linear.row(y), w, table, o);
    }
  });
}

}  // namespace vlight::lightfield
