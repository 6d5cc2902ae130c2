// The sRGB decode (IEC 61966-2-1) of eight display values in [0, 1) without a table: the
// per-frame decode of every display-space blend and fit (blend.cpp's epilogue, the fitted
// models' decode_span_avx2). A detail of lightfield's targets, not of its API.
//
// For x > 0.04045, ((x + 0.055) / 1.055)^2.4 = 2^(2.4 e) m^2.4 with (x + 0.055) / 1.055 = 2^e m,
// m in [1, 2) and e in [-4, -1]: the power of two from an 8-entry register table (vpermps),
// m^2.4 from a degree-6 polynomial in t = 2m - 3 (Chebyshev interpolation at 7 nodes, relative
// error 2.6e-7 in float). Below, x / 12.92. No gathers: the 4096-entry table it replaced cost
// two gathers per eight values.
#pragma once

#include "vlight/lightfield/detail/cpu_features.h"

#if VLIGHT_X86_SIMD
#include <immintrin.h>

namespace vlight::lightfield::detail {

// x in [0, 1) (the caller clamps; values at or above 1 take the exact curve).
__attribute__((target("avx2,fma"))) inline __m256 srgb_decode_unit_avx2(__m256 x) {
  const __m256 y =
      _mm256_mul_ps(_mm256_add_ps(x, _mm256_set1_ps(0.055f)), _mm256_set1_ps(float(1.0 / 1.055)));
  const __m256i bits = _mm256_castps_si256(y);
  // e + 4 in [0, 3] for y in [2^-4, 1) (x > 0.04045 gives y > 0.0895); clamped for the lanes
  // that take the linear branch.
  __m256i idx = _mm256_sub_epi32(_mm256_srli_epi32(bits, 23), _mm256_set1_epi32(127 - 4));
  idx = _mm256_max_epi32(_mm256_min_epi32(idx, _mm256_set1_epi32(7)), _mm256_setzero_si256());
  const __m256 m = _mm256_castsi256_ps(_mm256_or_si256(
      _mm256_and_si256(bits, _mm256_set1_epi32(0x007fffff)), _mm256_set1_epi32(0x3f800000)));
  const __m256 t = _mm256_fmsub_ps(m, _mm256_set1_ps(2.0f), _mm256_set1_ps(3.0f));
  __m256 p = _mm256_set1_ps(-1.79438193e-05f);
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(0.000122425976f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(-0.00109714887f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(0.0219507627f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(0.493953109f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(2.11694264f));
  p = _mm256_fmadd_ps(p, t, _mm256_set1_ps(2.64617777f));
  // 2^(2.4 e) for e = -4 .. -1 (lanes 0..3); the rest unused.
  const __m256 pow2 = _mm256_setr_ps(0.00128858194f, 0.00680117628f, 0.0358968236f, 0.189464571f,
                                     1.0f, 1.0f, 1.0f, 1.0f);
  const __m256 curve = _mm256_mul_ps(p, _mm256_permutevar8x32_ps(pow2, idx));
  const __m256 linear = _mm256_mul_ps(x, _mm256_set1_ps(float(1.0 / 12.92)));
  return _mm256_blendv_ps(curve, linear, _mm256_cmp_ps(x, _mm256_set1_ps(0.04045f), _CMP_LE_OQ));
}

}  // namespace vlight::lightfield::detail
#endif
