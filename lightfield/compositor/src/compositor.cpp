#include "vlight/lightfield/compositor.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <type_traits>

#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/detail/eq1.h"

namespace vlight::lightfield {

#if VLIGHT_X86_SIMD
__attribute__((target("avx2,f16c,fma"))) void detail::composite_avx2(const float* S, const float* M,
                                                                     const float* K,
                                                                     const uint16_t* A, float t,
                                                                     size_t pixels, float* out) {
  const detail::Eq1Avx2 eq1(t);
  size_t p = 0;
  for (; p + 8 <= pixels; p += 8) {
    const float* s = S + 3 * p;
    eq1.store8(_mm256_loadu_ps(s), _mm256_loadu_ps(s + 8), _mm256_loadu_ps(s + 16), M, K, A, p,
               out + 3 * p);
  }
  detail::composite_portable(S, M, K, A, t, p, pixels, out);
}
#endif

void composite_span(const float* S, const float* M, const float* K, const uint16_t* A, float t,
                    size_t pixels, float* out) {
#if VLIGHT_X86_SIMD
  if (detail::have_avx2_fma_f16c()) return detail::composite_avx2(S, M, K, A, t, pixels, out);
#endif
  detail::composite_portable(S, M, K, A, t, 0, pixels, out);
}

void composite_span(const float* S, const float* M, const float* K, const float* A, float t,
                    size_t pixels, float* out) {
  detail::composite_portable(S, M, K, A, t, 0, pixels, out);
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
