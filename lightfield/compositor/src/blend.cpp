#include "vlight/lightfield/blend.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstdlib>
#include <cstring>

#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/detail/eq1.h"
#include "vlight/lightfield/image.h"

namespace vlight::lightfield {
namespace {

// `eq1`'s pointers are at pixel -first of this span (the span starts `first` pixels into the
// one they were given for).
void blend_portable(const BlendInput* in, int count, size_t begin, size_t end, float* out,
                    const Eq1Layers* eq1 = nullptr, size_t first = 0) {
  const float* t = detail::half_to_float_table();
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
  if (eq1) {
    const size_t n = (end - begin) / 3;
    const float* M = eq1->M ? eq1->M + first : nullptr;
    const float* K = eq1->K ? eq1->K + first : nullptr;
    const uint16_t* A = eq1->A ? eq1->A + 3 * first : nullptr;
    detail::composite_portable(out + begin, M, K, A, eq1->t, 0, n, out + begin);
  }
}

#if VLIGHT_X86_SIMD
// 8 pixels (24 values) per step in three 8-lane vectors; channel pattern of lane l of vector v
// is (8 v + l) % 3, so each input gets three pre-arranged weight vectors.
__attribute__((target("avx2,f16c,fma"))) void blend_avx2(const BlendInput* in, int count,
                                                         size_t begin, size_t end, float* out,
                                                         const Eq1Layers* eq1) {
  __m256 w[kMaxBlendInputs][3];
  for (int i = 0; i < count; ++i)
    for (int v = 0; v < 3; ++v) {
      alignas(32) float lanes[8];
      for (int l = 0; l < 8; ++l) lanes[l] = in[i].weight[(8 * v + l) % 3];
      w[i][v] = _mm256_load_ps(lanes);
    }
  // With Eq. 1, it is applied to each block before the sums leave the registers: (1 - t) is
  // folded into the weights, and the sums of finite half images with finite weights need no
  // finiteness mask.
  const detail::Eq1Avx2 e(eq1 ? eq1->t : 0.0f);
  if (eq1)
    for (int i = 0; i < count; ++i)
      for (int v = 0; v < 3; ++v) w[i][v] = _mm256_mul_ps(w[i][v], _mm256_set1_ps(1.0f - eq1->t));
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
    if (eq1) {
      const size_t p = (j - begin) / 3;
      e.store8<false>(a0, a1, a2, eq1->M, eq1->K, eq1->A, p, out + j);
      e.store8<false>(a3, a4, a5, eq1->M, eq1->K, eq1->A, p + 8, out + j + 24);
      continue;
    }
    _mm256_storeu_ps(out + j, a0);
    _mm256_storeu_ps(out + j + 8, a1);
    _mm256_storeu_ps(out + j + 16, a2);
    _mm256_storeu_ps(out + j + 24, a3);
    _mm256_storeu_ps(out + j + 32, a4);
    _mm256_storeu_ps(out + j + 40, a5);
  }
  if (j < end) blend_portable(in, count, j, end, out, eq1, (j - begin) / 3);
}
#endif

[[maybe_unused]] bool have_avx2() { return detail::have_avx2_fma_f16c(); }

}  // namespace

const char* blend_implementation() { return have_avx2() ? "avx2+f16c" : "portable"; }

void blend_span(const BlendInput* inputs, int count, size_t begin, size_t end, float* out,
                const Eq1Layers* eq1) {
  if (count > kMaxBlendInputs) count = kMaxBlendInputs;
#if VLIGHT_X86_SIMD
  if (have_avx2()) return blend_avx2(inputs, std::max(count, 0), begin, end, out, eq1);
#endif
  blend_portable(inputs, std::max(count, 0), begin, end, out, eq1);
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

}  // namespace vlight::lightfield
