#include "vlight/lightfield/compositor.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <type_traits>

#include "vlight/lightfield/detail/cpu_features.h"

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

}  // namespace vlight::lightfield
