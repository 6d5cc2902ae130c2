#include "vlight/lightfield/blend.h"

#include <immintrin.h>
#include <tbb/parallel_for.h>

#include <cstdlib>
#include <cstring>

#include "cpu_features.h"
#include "vlight/lightfield/image.h"

namespace vlight::lightfield {
namespace {

// binary16 -> float for the portable path: a 256 KiB table built once.
struct HalfTable {
  float v[65536];
  HalfTable() {
    for (uint32_t h = 0; h < 65536; ++h) v[h] = half_to_float(uint16_t(h));
  }
};
const HalfTable& half_table() {
  static const HalfTable table;
  return table;
}

void blend_portable(const BlendInput* in, int count, size_t begin, size_t end, float* out) {
  const float* t = half_table().v;
  std::memset(out + begin, 0, (end - begin) * sizeof(float));
  for (int i = 0; i < count; ++i) {
    const uint16_t* p = in[i].pixels;
    const float w0 = in[i].weight[0], w1 = in[i].weight[1], w2 = in[i].weight[2];
    for (size_t j = begin; j < end; j += 3) {
      out[j] += w0 * t[p[j]];
      out[j + 1] += w1 * t[p[j + 1]];
      out[j + 2] += w2 * t[p[j + 2]];
    }
  }
}

// 8 pixels (24 values) per step in three 8-lane vectors; channel pattern of lane l of vector v
// is (8 v + l) % 3, so each input gets three pre-arranged weight vectors.
__attribute__((target("avx2,f16c,fma"))) void blend_avx2(const BlendInput* in, int count,
                                                         size_t begin, size_t end, float* out) {
  __m256 w[kMaxBlendInputs][3];
  for (int i = 0; i < count; ++i)
    for (int v = 0; v < 3; ++v) {
      alignas(32) float lanes[8];
      for (int l = 0; l < 8; ++l) lanes[l] = in[i].weight[(8 * v + l) % 3];
      w[i][v] = _mm256_load_ps(lanes);
    }
  size_t j = begin;
  for (; j + 48 <= end; j += 48) {
    __m256 a0 = _mm256_setzero_ps(), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0;
    for (int i = 0; i < count; ++i) {
      const __m128i* p = reinterpret_cast<const __m128i*>(in[i].pixels + j);
      a0 = _mm256_fmadd_ps(w[i][0], _mm256_cvtph_ps(_mm_loadu_si128(p + 0)), a0);
      a1 = _mm256_fmadd_ps(w[i][1], _mm256_cvtph_ps(_mm_loadu_si128(p + 1)), a1);
      a2 = _mm256_fmadd_ps(w[i][2], _mm256_cvtph_ps(_mm_loadu_si128(p + 2)), a2);
      a3 = _mm256_fmadd_ps(w[i][0], _mm256_cvtph_ps(_mm_loadu_si128(p + 3)), a3);
      a4 = _mm256_fmadd_ps(w[i][1], _mm256_cvtph_ps(_mm_loadu_si128(p + 4)), a4);
      a5 = _mm256_fmadd_ps(w[i][2], _mm256_cvtph_ps(_mm_loadu_si128(p + 5)), a5);
    }
    _mm256_storeu_ps(out + j, a0);
    _mm256_storeu_ps(out + j + 8, a1);
    _mm256_storeu_ps(out + j + 16, a2);
    _mm256_storeu_ps(out + j + 24, a3);
    _mm256_storeu_ps(out + j + 32, a4);
    _mm256_storeu_ps(out + j + 40, a5);
  }
  if (j < end) blend_portable(in, count, j, end, out);
}

__attribute__((target("avx2,f16c,fma"))) void mask_ambient_avx2(float* out, const float* K,
                                                                const uint16_t* A, float t,
                                                                size_t pixels) {
  const __m256 tv = _mm256_set1_ps(t);
  size_t p = 0;
  // 8 pixels = 24 values per step; K is expanded to the RGB pattern with permutes.
  const __m256i i0 = _mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2);
  const __m256i i1 = _mm256_setr_epi32(2, 3, 3, 3, 4, 4, 4, 5);
  const __m256i i2 = _mm256_setr_epi32(5, 5, 6, 6, 6, 7, 7, 7);
  for (; p + 8 <= pixels; p += 8) {
    float* o = out + 3 * p;
    __m256 v0 = _mm256_loadu_ps(o), v1 = _mm256_loadu_ps(o + 8), v2 = _mm256_loadu_ps(o + 16);
    if (K) {
      const __m256 k = _mm256_loadu_ps(K + p);
      v0 = _mm256_mul_ps(v0, _mm256_permutevar8x32_ps(k, i0));
      v1 = _mm256_mul_ps(v1, _mm256_permutevar8x32_ps(k, i1));
      v2 = _mm256_mul_ps(v2, _mm256_permutevar8x32_ps(k, i2));
    }
    if (A) {
      const __m128i* a = reinterpret_cast<const __m128i*>(A + 3 * p);
      v0 = _mm256_fmadd_ps(tv, _mm256_cvtph_ps(_mm_loadu_si128(a)), v0);
      v1 = _mm256_fmadd_ps(tv, _mm256_cvtph_ps(_mm_loadu_si128(a + 1)), v1);
      v2 = _mm256_fmadd_ps(tv, _mm256_cvtph_ps(_mm_loadu_si128(a + 2)), v2);
    }
    _mm256_storeu_ps(o, v0);
    _mm256_storeu_ps(o + 8, v1);
    _mm256_storeu_ps(o + 16, v2);
  }
  const float* table = half_table().v;
  for (; p < pixels; ++p)
    for (int c = 0; c < 3; ++c) {
      float v = out[3 * p + c] * (K ? K[p] : 1.0f);
      out[3 * p + c] = A ? v + t * table[A[3 * p + c]] : v;
    }
}

void mask_ambient_portable(float* out, const float* K, const uint16_t* A, float t, size_t pixels) {
  const float* table = half_table().v;
  for (size_t p = 0; p < pixels; ++p)
    for (int c = 0; c < 3; ++c) {
      float v = out[3 * p + c] * (K ? K[p] : 1.0f);
      out[3 * p + c] = A ? v + t * table[A[3 * p + c]] : v;
    }
}

bool have_avx2() { return detail::have_avx2_fma_f16c(); }

}  // namespace

const char* blend_implementation() { return have_avx2() ? "avx2+f16c" : "portable"; }

void blend_span(const BlendInput* inputs, int count, size_t begin, size_t end, float* out) {
  if (count <= 0) {
    std::memset(out + begin, 0, (end - begin) * sizeof(float));
    return;
  }
  if (count > kMaxBlendInputs) count = kMaxBlendInputs;
  if (have_avx2()) blend_avx2(inputs, count, begin, end, out);
  else blend_portable(inputs, count, begin, end, out);
}

void blend(const BlendInput* inputs, int count, size_t elements, float* out) {
  constexpr size_t kChunk = 3 * 8 * 2048;  // 16k pixels per task
  tbb::parallel_for(tbb::blocked_range<size_t>(0, (elements + kChunk - 1) / kChunk),
                    [&](const tbb::blocked_range<size_t>& r) {
                      for (size_t c = r.begin(); c < r.end(); ++c) {
                        size_t b = c * kChunk, e = std::min(elements, b + kChunk);
                        blend_span(inputs, count, b, e, out);
                      }
                    });
}

void mask_and_ambient_span(float* out, const float* K, const uint16_t* A, float t, size_t pixels) {
  if (!K && !A) return;
  if (have_avx2()) mask_ambient_avx2(out, K, A, t, pixels);
  else mask_ambient_portable(out, K, A, t, pixels);
}

}  // namespace vlight::lightfield
