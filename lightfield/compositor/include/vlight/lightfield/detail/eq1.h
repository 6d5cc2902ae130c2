// Eq. 1, I = (1 - t) * M * K * S + t * A, written once: the scalar form and the AVX2 form of
// 8 pixels, used by composite_span (compositor.cpp) and by the blend kernel's fused epilogue
// (blend.cpp) and nearfield's segment kernel, so that every path composites with the same
// arithmetic. A detail of lightfield's targets, not of its API.
#pragma once

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "vlight/lightfield/detail/cpu_features.h"

namespace vlight::lightfield::detail {

// One value: (1 - t) m s + t a, 0 where not finite.
inline float eq1(float s, float m, float a, float t) {
  const float v = (1.0f - t) * m * s + t * a;
  return std::isfinite(v) ? v : 0.0f;
}

// Pixels [begin, end): out = Eq. 1 of S, M, K (one float per pixel, null = 1) and A (RGB, float
// or binary16, null = 0). out may be S.
template <class Ambient>
void composite_portable(const float* S, const float* M, const float* K, const Ambient* A, float t,
                        size_t begin, size_t end, float* out) {
  const float* table = half_to_float_table();
  for (size_t p = begin; p < end; ++p) {
    const float m = (M ? M[p] : 1.0f) * (K ? K[p] : 1.0f);
    for (int c = 0; c < 3; ++c) {
      float a = 0.0f;
      if constexpr (std::is_same_v<Ambient, uint16_t>)
        a = A ? table[A[3 * p + c]] : 0.0f;
      else
        a = A ? A[3 * p + c] : 0.0f;
      out[3 * p + c] = eq1(S[3 * p + c], m, a, t);
    }
  }
}

#if VLIGHT_X86_SIMD
// Eq. 1 on `pixels` pixels with AVX2 (Eq1Avx2 below, 8 pixels a step), compositor.cpp.
void composite_avx2(const float* S, const float* M, const float* K, const uint16_t* A, float t,
                    size_t pixels, float* out);

// Eq. 1 on 8 interleaved RGB pixels held in three vectors; M and K are expanded to the RGB
// pattern with permutes, non-finite results become 0.
struct Eq1Avx2 {
  __m256 tv, sv, inf, sign;
  __m256i i0, i1, i2;
  __attribute__((target("avx2"))) explicit Eq1Avx2(float t)
      : tv(_mm256_set1_ps(t)),
        sv(_mm256_set1_ps(1.0f - t)),
        inf(_mm256_set1_ps(INFINITY)),
        sign(_mm256_set1_ps(-0.0f)),
        i0(_mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2)),
        i1(_mm256_setr_epi32(2, 3, 3, 3, 4, 4, 4, 5)),
        i2(_mm256_setr_epi32(5, 5, 6, 6, 6, 7, 7, 7)) {}

  // S's 8 pixels in v0..v2 (pixel p of M, K, A), I stored at `out`. `kGeneral`: S as given
  // (times 1 - t, non-finite results 0); false: S already times (1 - t) and finite (the blend).
  template <bool kGeneral = true>
  __attribute__((target("avx2,f16c,fma"), always_inline)) inline void store8(
      __m256 v0, __m256 v1, __m256 v2, const float* M, const float* K, const uint16_t* A, size_t p,
      float* out) const {
    if constexpr (kGeneral) {
      v0 = _mm256_mul_ps(sv, v0);
      v1 = _mm256_mul_ps(sv, v1);
      v2 = _mm256_mul_ps(sv, v2);
    }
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
    if constexpr (kGeneral) {
      v0 = finite(v0);
      v1 = finite(v1);
      v2 = finite(v2);
    }
    _mm256_storeu_ps(out, v0);
    _mm256_storeu_ps(out + 8, v1);
    _mm256_storeu_ps(out + 16, v2);
  }

 private:
  __attribute__((target("avx2"), always_inline)) inline __m256 finite(__m256 v) const {
    return _mm256_and_ps(v, _mm256_cmp_ps(_mm256_andnot_ps(sign, v), inf, _CMP_LT_OQ));
  }
};
#endif

}  // namespace vlight::lightfield::detail
