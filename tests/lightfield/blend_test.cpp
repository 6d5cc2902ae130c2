#include "vlight/lightfield/blend.h"

#include <gtest/gtest.h>

#include <cmath>

#include "test_support.h"
#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/image.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

std::vector<uint16_t> random_halves(size_t n, unsigned salt) {
  std::mt19937 r(seed() + salt);
  std::uniform_real_distribution<float> u(0.0f, 4.0f);
  std::vector<uint16_t> v(n);
  for (auto& h : v) h = float_to_half(u(r));
  return v;
}

TEST(Half, ConversionRoundTrips) {
  for (float f : {0.0f, 1.0f, 0.5f, 0.18f, 65504.0f, 1e-5f, -2.0f}) {
    float back = half_to_float(float_to_half(f));
    EXPECT_NEAR(back, f, std::abs(f) * 1e-3 + 1e-7) << f;
  }
  EXPECT_EQ(half_to_float(0x3c00), 1.0f);
}

// Reference blend in double.
void reference(const std::vector<BlendInput>& in, size_t n, std::vector<double>* out) {
  out->assign(n, 0.0);
  for (const auto& b : in)
    for (size_t j = 0; j < n; ++j)
      (*out)[j] += double(b.weight[j % 3]) * half_to_float(b.pixels[j]);
}

TEST(Blend, MatchesReferenceForEveryKAndOddSizes) {
  std::printf("blend implementation: %s\n", blend_implementation());
  for (int k : {0, 1, 2, 3, 4, 8, 17}) {
    for (size_t pixels :
         {size_t(1), size_t(7), size_t(16), size_t(33), size_t(1000), size_t(4099)}) {
      const size_t n = pixels * 3;
      std::vector<std::vector<uint16_t>> data;
      std::vector<BlendInput> in(k);
      for (int i = 0; i < k; ++i) {
        data.push_back(random_halves(n, unsigned(i * 131 + pixels)));
        in[i].pixels = data.back().data();
        for (int c = 0; c < 3; ++c) in[i].weight[c] = 0.1f * float(i + 1) + 0.05f * float(c);
      }
      std::vector<double> ref;
      reference(in, n, &ref);
      std::vector<float> out(n, -1.0f);
      blend(in.data(), k, n, out.data());
      for (size_t j = 0; j < n; ++j)
        ASSERT_NEAR(out[j], ref[j], 1e-5 * (1.0 + std::abs(ref[j]))) << "k=" << k << " j=" << j;
      // A sub-span touches only its own elements.
      std::vector<float> part(n, -7.0f);
      if (pixels > 4) {
        blend_span(in.data(), k, 3, n - 3, part.data());
        EXPECT_EQ(part[0], -7.0f);
        EXPECT_EQ(part[n - 1], -7.0f);
        for (size_t j = 3; j < n - 3; ++j)
          ASSERT_NEAR(part[j], ref[j], 1e-5 * (1.0 + std::abs(ref[j])));
      }
    }
  }
}

TEST(Blend, SingleImageWithUnitWeightIsExact) {
  auto h = random_halves(3 * 999, 5);
  BlendInput in;
  in.pixels = h.data();
  in.weight[0] = in.weight[1] = in.weight[2] = 1.0f;
  std::vector<float> out(h.size());
  blend(&in, 1, h.size(), out.data());
  for (size_t j = 0; j < h.size(); ++j) ASSERT_EQ(out[j], half_to_float(h[j]));
}

// Eq. 1 (compositor.h's composite_span) on a span: the SIMD path against the formula, with
// every layer, and non-finite values made 0.
TEST(Blend, CompositeSpanIsEquationOne) {
  const size_t pixels = 37;
  auto a = random_halves(pixels * 3, 9);
  std::vector<float> K(pixels), M(pixels), S(pixels * 3), out(pixels * 3), Af(pixels * 3);
  for (size_t p = 0; p < pixels; ++p)
    K[p] = float(p) / pixels, M[p] = 1.0f - 0.5f * float(p) / pixels;
  for (size_t j = 0; j < S.size(); ++j) S[j] = 0.01f * float(j), Af[j] = half_to_float(a[j]);
  S[5] = NAN;
  S[7] = INFINITY;
  for (const float t : {0.0f, 0.25f, 1.0f}) {
    composite_span(S.data(), M.data(), K.data(), a.data(), t, pixels, out.data());
    for (size_t j = 0; j < out.size(); ++j) {
      const float want = (1 - t) * M[j / 3] * K[j / 3] * S[j] + t * half_to_float(a[j]);
      ASSERT_NEAR(out[j], std::isfinite(want) ? want : 0.0f, 1e-5) << j << " t " << t;
    }
    std::vector<float> viaf(pixels * 3);
    composite_span(S.data(), M.data(), K.data(), Af.data(), t, pixels, viaf.data());
    for (size_t j = 0; j < out.size(); ++j) ASSERT_NEAR(viaf[j], out[j], 1e-5) << j;
  }
  // In place, without M or K.
  std::vector<float> in_place = S;
  composite_span(in_place.data(), nullptr, nullptr, a.data(), 0.25f, pixels, in_place.data());
  for (size_t j = 8; j < in_place.size(); ++j)
    ASSERT_NEAR(in_place[j], 0.75f * S[j] + 0.25f * half_to_float(a[j]), 1e-5);
}

}  // namespace
}  // namespace vlight::test

namespace vlight::test {
namespace {

using namespace vlight::lightfield;

// The 8-bit light-space blend against a scalar reference: every plane count, odd span sizes,
// the identity and a decode epilogue (a table of x^2, exact x^2 at and above 1), with and
// without Eq. 1.
TEST(BlendU8, MatchesReferenceWithEpilogueAndEquationOne) {
  auto r = rng();
  std::uniform_int_distribution<int> code(0, 255);
  std::uniform_real_distribution<float> u(-0.004f, 0.006f);
  constexpr int kSegments = 64;
  std::vector<float> table(kSegments + 2);
  for (int i = 0; i <= kSegments + 1; ++i) table[i] = float(i) / kSegments * float(i) / kSegments;
  for (int count : {0, 1, 3, 25}) {
    // 2100 pixels: more than one tile of the AVX2 path.
    for (size_t pixels : {size_t(1), size_t(17), size_t(64), size_t(101), size_t(2100)}) {
      const size_t n = pixels * 3;
      std::vector<std::vector<uint8_t>> planes(static_cast<size_t>(count), std::vector<uint8_t>(n));
      std::vector<BlendInput8> in(static_cast<size_t>(count));
      for (int i = 0; i < count; ++i) {
        for (auto& c : planes[size_t(i)]) c = uint8_t(code(r));
        in[size_t(i)].codes = planes[size_t(i)].data();
        for (float& w : in[size_t(i)].weight) w = u(r);
      }
      const float bias[3] = {0.1f, 0.3f, -0.05f};
      std::vector<float> M(pixels), K(pixels);
      std::vector<uint16_t> A(n);
      for (size_t p = 0; p < pixels; ++p) M[p] = 0.5f + 0.5f * float(p % 2), K[p] = 0.75f;
      for (size_t j = 0; j < n; ++j) A[j] = float_to_half(0.2f + 0.01f * float(j % 7));
      for (bool decode : {false, true})
        for (bool composite : {false, true}) {
          BlendEpilogue ep;
          ep.scale[0] = 1.0f, ep.scale[1] = 2.0f, ep.scale[2] = 0.5f;
          if (decode) {
            ep.table = table.data();
            ep.segments = kSegments;
            ep.exact = [](float x) { return x * x; };
          }
          const Eq1Layers eq1{M.data(), K.data(), A.data(), 0.25f};
          std::vector<float> got(n, -7.0f);
          // From pixel 0, and from pixel 27 with the Eq. 1 layers at that pixel (a band).
          const size_t from = pixels > 40 ? 27 : 0;
          blend_span_u8(in.data(), count, bias, ep, 0, 3 * from, got.data(),
                        composite ? &eq1 : nullptr);
          const Eq1Layers band{M.data() + from, K.data() + from, A.data() + 3 * from, 0.25f};
          blend_span_u8(in.data(), count, bias, ep, 3 * from, n, got.data(),
                        composite ? &band : nullptr);
          for (size_t j = 0; j < n; ++j) {
            float s = bias[j % 3];
            for (int i = 0; i < count; ++i)
              s += in[size_t(i)].weight[j % 3] * float(planes[size_t(i)][j]);
            s = s > 0 ? s : 0;
            if (decode) {
              const float p = std::min(s, 1.0f) * kSegments;
              const int k = std::min(int(p), kSegments - 1);
              s = s >= 1.0f ? s * s : table[size_t(k)] + (p - float(k)) * (table[k + 1] - table[k]);
            }
            s *= ep.scale[j % 3];
            if (composite) s = 0.75f * M[j / 3] * K[j / 3] * s + 0.25f * half_to_float(A[j]);
            // The AVX2 path's fixed point (blend.h): 255 count / (2 f) before the epilogue,
            // times the decode's slope (<= 2 here) and the scale (<= 2).
            double max_w = 0, sum_w = 0;
            for (int i = 0; i < count; ++i) {
              max_w = std::max(max_w, double(std::abs(in[size_t(i)].weight[j % 3])));
              sum_w += std::abs(in[size_t(i)].weight[j % 3]);
            }
            const double f = max_w > 0 ? std::min(32767.0 / max_w, 2.1e9 / (255.0 * sum_w)) : 1;
            const double fixed = 255.0 * count / (2 * f) * 4.0;
            ASSERT_NEAR(got[j], s, 1e-4f * (1.0f + std::abs(s)) + fixed)
                << "count " << count << " pixels " << pixels << " decode " << decode
                << " composite " << composite << " j " << j;
          }
        }
    }
  }
}

}  // namespace
}  // namespace vlight::test
