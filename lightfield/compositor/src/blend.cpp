#include "vlight/lightfield/blend.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <cstring>

#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/detail/eq1.h"
#include "vlight/lightfield/detail/srgb_avx2.h"
#include "vlight/lightfield/image.h"

namespace vlight::lightfield {
namespace {

// Eq. 1 in place on out[begin, end), `eq1`'s layers at pixel -first of the span (the portable
// paths and the vector paths' remainders).
void composite_tail(const Eq1Layers& eq1, size_t begin, size_t end, size_t first, float* out) {
  const float* M = eq1.M ? eq1.M + first : nullptr;
  const float* K = eq1.K ? eq1.K + first : nullptr;
  const uint16_t* A = eq1.A ? eq1.A + 3 * first : nullptr;
  detail::composite_portable(out + begin, M, K, A, eq1.t, 0, (end - begin) / 3, out + begin);
}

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
  if (eq1) composite_tail(*eq1, begin, end, first, out);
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
  // Each input's next lines asked for 256 bytes ahead: many inputs are many short streams
  // (kernel over 36 images: 16 ms instead of 24-29 ms at 1920x1080, 2 cores).
  constexpr size_t pf = 256;
  size_t j = begin;
  for (; j + 48 <= end; j += 48) {
    __m256 a0 = _mm256_setzero_ps(), a1 = a0, a2 = a0, a3 = a0, a4 = a0, a5 = a0;
    for (int i = 0; i < count; ++i) {
      const __m128i* p = reinterpret_cast<const __m128i*>(in[i].pixels + j);
      _mm_prefetch(reinterpret_cast<const char*>(p) + pf, _MM_HINT_T0);
      _mm_prefetch(reinterpret_cast<const char*>(p) + pf + 64, _MM_HINT_T0);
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

float apply_epilogue(const BlendEpilogue& e, float v, int c) {
  v = v > 0.0f ? v : 0.0f;  // NaN -> 0 too
  if (e.table) {
    if (v >= 1.0f) {
      v = e.exact(v);
    } else {
      const float p = v * float(e.segments);
      const int i = std::min(int(p), e.segments - 1);
      v = e.table[i] + (p - float(i)) * (e.table[i + 1] - e.table[i]);
    }
  }
  return e.scale[c] * v;
}

void blend_u8_portable(const BlendInput8* in, int count, const float bias[3],
                       const BlendEpilogue& ep, size_t begin, size_t end, float* out,
                       const Eq1Layers* eq1, size_t first = 0) {
  for (size_t j = begin; j < end; j += 3) {
    float a0 = bias[0], a1 = bias[1], a2 = bias[2];
    for (int i = 0; i < count; ++i) {
      const uint8_t* q = in[i].codes + j;
      a0 += in[i].weight[0] * float(q[0]);
      a1 += in[i].weight[1] * float(q[1]);
      a2 += in[i].weight[2] * float(q[2]);
    }
    out[j] = apply_epilogue(ep, a0, 0);
    out[j + 1] = apply_epilogue(ep, a1, 1);
    out[j + 2] = apply_epilogue(ep, a2, 2);
  }
  if (eq1) composite_tail(*eq1, begin, end, first, out);
}

#if VLIGHT_X86_SIMD
#define VLIGHT_AVX2 __attribute__((target("avx2,f16c,fma")))

// x[(8 v + l) % 3] in lane l: an RGB triple in vector v of a 24-value block.
VLIGHT_AVX2 inline __m256 rgb_pattern(const float* x, int v) {
  alignas(32) float lanes[8];
  for (int l = 0; l < 8; ++l) lanes[l] = x[(8 * v + l) % 3];
  return _mm256_load_ps(lanes);
}

// The epilogue on 8 values: clamp at 0, the decode (the sRGB polynomial, or the table; exact at
// and above 1), the scale.
VLIGHT_AVX2 inline __m256 finish_u8(__m256 a, __m256 scale, const BlendEpilogue& ep) {
  __m256 x = _mm256_max_ps(a, _mm256_setzero_ps());  // NaN -> 0
  if (ep.table) {
    const __m256 one = _mm256_set1_ps(1.0f);
    const __m256 over = _mm256_cmp_ps(x, one, _CMP_GE_OQ);
    __m256 d;
    if (ep.srgb) {
      d = detail::srgb_decode_unit_avx2(_mm256_min_ps(x, _mm256_set1_ps(0.99999994f)));
    } else {
      const __m256 t = _mm256_mul_ps(_mm256_min_ps(x, one), _mm256_set1_ps(float(ep.segments)));
      const __m256i i =
          _mm256_min_epi32(_mm256_cvttps_epi32(t), _mm256_set1_epi32(ep.segments - 1));
      const __m256 f = _mm256_sub_ps(t, _mm256_cvtepi32_ps(i));
      const __m256 v0 = _mm256_i32gather_ps(ep.table, i, 4);
      const __m256 v1 = _mm256_i32gather_ps(ep.table + 1, i, 4);
      d = _mm256_fmadd_ps(f, _mm256_sub_ps(v1, v0), v0);
    }
    if (int m = _mm256_movemask_ps(over)) {
      alignas(32) float raw[8], dec[8];
      _mm256_store_ps(raw, x);
      _mm256_store_ps(dec, d);
      for (int l = 0; l < 8; ++l)
        if (m & (1 << l)) dec[l] = ep.exact(raw[l]);
      d = _mm256_load_ps(dec);
    }
    x = d;
  }
  return _mm256_mul_ps(x, scale);
}

// The fixed-point weights of blend_u8_avx2: q_ic = round(w_ic f_c), f_c as large as keeps every
// |q_ic| <= 32767 and every sum of 255 |q_ic| within int32; *inv = 1 / f_c.
struct FixedWeights {
  // Per pair of planes (a, b) and vector v of a 24-value block, 16 int16 weights: lane 2l is
  // plane a's, lane 2l + 1 plane b's, for value 8 v + l's channel (an odd count's last pair:
  // b = a with weight 0).
  alignas(32) int16_t q[(kMaxBlendInputs + 1) / 2][3][16];
  float inv[3] = {1, 1, 1};
};

void fixed_weights(const BlendInput8* in, int count, FixedWeights* out) {
  double f[3];
  for (int c = 0; c < 3; ++c) {
    double max_w = 0, sum_w = 0;
    for (int i = 0; i < count; ++i) {
      const double w = std::abs(double(in[i].weight[c]));
      if (!std::isfinite(w)) continue;
      max_w = std::max(max_w, w);
      sum_w += w;
    }
    f[c] = max_w > 0 ? std::min(32767.0 / max_w, 2.1e9 / (255.0 * sum_w)) : 1.0;
    out->inv[c] = float(1.0 / f[c]);
  }
  auto quantise = [&](int i, int c) -> int16_t {
    const double w = i < count ? double(in[i].weight[c]) * f[c] : 0.0;
    return std::isfinite(w) ? int16_t(std::clamp(std::lround(w), -32767L, 32767L)) : int16_t(0);
  };
  for (int p = 0; p < (count + 1) / 2; ++p)
    for (int v = 0; v < 3; ++v)
      for (int l = 0; l < 8; ++l) {
        const int c = (8 * v + l) % 3;
        out->q[p][v][2 * l] = quantise(2 * p, c);
        out->q[p][v][2 * l + 1] = quantise(2 * p + 1, c);
      }
}

// Two planes' 8 codes each, interleaved and widened to 16 int16 (a0 b0 a1 b1 ...), times their
// weights and summed in pairs: 8 int32 sums (vpmaddwd).
VLIGHT_AVX2 inline __m256i madd_pair(const uint8_t* a, const uint8_t* b, const int16_t* w) {
  const __m128i x = _mm_unpacklo_epi8(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(a)),
                                      _mm_loadl_epi64(reinterpret_cast<const __m128i*>(b)));
  return _mm256_madd_epi16(_mm256_cvtepu8_epi16(x),
                           _mm256_load_si256(reinterpret_cast<const __m256i*>(w)));
}

// 8 pixels (24 values) in three vectors, the channel pattern rotated; the codes in fixed point,
// two planes per vpmaddwd, up to 16 pairs per pass over a tile of int32 sums in L1; then the
// sums back to float, the epilogue's decode (the sRGB polynomial, or the table by gathers), and
// Eq. 1 in the same pass.
VLIGHT_AVX2 void blend_u8_avx2(const BlendInput8* in, int count, const float bias[3],
                               const BlendEpilogue& ep, size_t begin, size_t end, float* out,
                               const Eq1Layers* eq1) {
  FixedWeights fw;
  fixed_weights(in, count, &fw);
  const int pairs = (count + 1) / 2;
  const __m256 bias_v[3] = {rgb_pattern(bias, 0), rgb_pattern(bias, 1), rgb_pattern(bias, 2)};
  const __m256 inv_v[3] = {rgb_pattern(fw.inv, 0), rgb_pattern(fw.inv, 1), rgb_pattern(fw.inv, 2)};
  const __m256 scale_v[3] = {rgb_pattern(ep.scale, 0), rgb_pattern(ep.scale, 1),
                             rgb_pattern(ep.scale, 2)};
  const detail::Eq1Avx2 e(eq1 ? eq1->t : 0.0f);
  // Tiles of kTile values: each plane's codes stream through the tile contiguously (1.5 KB),
  // the sums stay in L1; 25 planes read 24 bytes at a time would defeat the prefetchers.
  constexpr size_t kTile = 48 * 128;
  alignas(32) int32_t acc[kTile];
  // Up to 32 planes per pass over the tile (kernel:24's 25 in one), each prefetched 256 bytes
  // ahead: measured 9.2 ms against 11.7 ms with 8 planes per pass and no prefetch, and 15 ms
  // for the float sums this replaced (BM_RenderLightSpace, 2 cores).
  constexpr int kPairsPerPass = 16;
  constexpr size_t kPrefetch = 256;
  size_t j = begin;
  for (; j + 48 <= end;) {
    const size_t n = std::min(kTile, (end - j) / 48 * 48);
    std::fill(acc, acc + n, 0);
    for (int p0 = 0; p0 < pairs; p0 += kPairsPerPass) {
      const int p1 = std::min(pairs, p0 + kPairsPerPass);
      for (size_t k = 0; k < n; k += 24)
        for (int v = 0; v < 3; ++v) {
          int32_t* a = acc + k + 8 * v;
          __m256i sum = _mm256_load_si256(reinterpret_cast<const __m256i*>(a));
          for (int p = p0; p < p1; ++p) {
            const uint8_t* qa = in[2 * p].codes + j + k + 8 * v;
            const uint8_t* qb = 2 * p + 1 < count ? in[2 * p + 1].codes + j + k + 8 * v : qa;
            if (v == 0) {  // many short streams: ask for each plane's next lines ahead
              _mm_prefetch(reinterpret_cast<const char*>(qa) + kPrefetch, _MM_HINT_T0);
              _mm_prefetch(reinterpret_cast<const char*>(qb) + kPrefetch, _MM_HINT_T0);
            }
            sum = _mm256_add_epi32(sum, madd_pair(qa, qb, fw.q[p][v]));
          }
          _mm256_store_si256(reinterpret_cast<__m256i*>(a), sum);
        }
    }
    for (size_t k = 0; k < n; k += 24) {
      __m256 v[3];
      for (int c = 0; c < 3; ++c) {
        const __m256 x = _mm256_cvtepi32_ps(
            _mm256_load_si256(reinterpret_cast<const __m256i*>(acc + k + 8 * c)));
        v[c] = finish_u8(_mm256_fmadd_ps(x, inv_v[c], bias_v[c]), scale_v[c], ep);
      }
      if (eq1) {
        e.store8<true>(v[0], v[1], v[2], eq1->M, eq1->K, eq1->A, (j + k - begin) / 3, out + j + k);
      } else {
        _mm256_storeu_ps(out + j + k, v[0]);
        _mm256_storeu_ps(out + j + k + 8, v[1]);
        _mm256_storeu_ps(out + j + k + 16, v[2]);
      }
    }
    j += n;
  }
  if (j < end) blend_u8_portable(in, count, bias, ep, j, end, out, eq1, (j - begin) / 3);
}
#undef VLIGHT_AVX2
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

void blend_span_u8(const BlendInput8* inputs, int count, const float bias[3],
                   const BlendEpilogue& epilogue, size_t begin, size_t end, float* out,
                   const Eq1Layers* eq1) {
  count = std::clamp(count, 0, kMaxBlendInputs);
#if VLIGHT_X86_SIMD
  if (have_avx2()) return blend_u8_avx2(inputs, count, bias, epilogue, begin, end, out, eq1);
#endif
  blend_u8_portable(inputs, count, bias, epilogue, begin, end, out, eq1);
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
