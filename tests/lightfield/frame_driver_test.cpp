// The one frame driver (frame.h): Eq. 1 on any producer's layers, the same by render() (bands,
// fused or not) and render_layers(), for layouts with and without M, K and A.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>

#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/frame.h"

namespace vlight::lightfield {
namespace {

// A producer whose layers are functions of the pixel, with every layout choice a switch. Its
// fused pass (when `fuse`) writes S then applies Eq. 1 from the eq1 layers, as the blend does.
class TestProducer final : public FrameProducer {
 public:
  int w = 37, h = 21;  // odd sizes: bands of 8 rows end short
  bool has_M = false, has_K = false, half_A = false, float_A = false, fuse = false;
  float a_scale = 1.0f;                     // another ambient view
  mutable std::atomic<int> fused_calls{0};  // counted from the driver's parallel bands
  std::vector<uint16_t> A_half;
  std::vector<float> A_float;

  float S_at(size_t p, int c) const { return 0.1f + 0.01f * float((p * 7 + c) % 50); }
  float M_at(size_t p) const { return float(p % 5) / 4.0f; }
  float K_at(size_t p) const { return float(p % 3) / 2.0f; }

  Status prepare(const VirtualLight&, FrameInfo* info) override {
    const size_t n = size_t(w) * h * 3;
    A_half.resize(n);
    A_float.resize(n);
    for (size_t i = 0; i < n; ++i) {
      A_float[i] = a_scale * (0.5f + 0.002f * float(i % 100));
      A_half[i] = float_to_half(A_float[i]);
      A_float[i] = half_to_float(A_half[i]);  // the same values either way
    }
    FrameLayout& L = info->layout;
    L.width = w;
    L.height = h;
    L.M = has_M;
    L.K = has_K;
    L.A_half = half_A ? A_half.data() : nullptr;
    L.A = float_A ? A_float.data() : nullptr;
    return {};
  }
  void fill_masks(int y0, int y1, float* M, float* K) const override {
    for (size_t p = size_t(y0) * w; p < size_t(y1) * w; ++p) {
      if (M) M[p - size_t(y0) * w] = M_at(p);
      if (K) K[p - size_t(y0) * w] = K_at(p);
    }
  }
  void fill_rows(int y0, int y1, float* S) const override {
    for (size_t p = size_t(y0) * w; p < size_t(y1) * w; ++p)
      for (int c = 0; c < 3; ++c) S[3 * p + c] = S_at(p, c);
  }
  bool fill_rows_composited(int y0, int y1, const Eq1Layers& eq1, float* I) const override {
    if (!fuse) return false;
    ++fused_calls;
    fill_rows(y0, y1, I);
    float* at = I + size_t(y0) * w * 3;
    composite_span(at, eq1.M, eq1.K, eq1.A, eq1.t, size_t(y1 - y0) * w, at);
    return true;
  }
  // Eq. 1 written out: I = (1 - t) M K S + t A.
  float expected(size_t p, int c, float t) const {
    const float M = has_M ? M_at(p) : 1.0f, K = has_K ? K_at(p) : 1.0f;
    const float A = (half_A || float_A) ? A_float[3 * p + c] : 0.0f;
    return (1 - t) * M * K * S_at(p, c) + t * A;
  }
};

TEST(FrameDriver, Eq1OnEveryLayoutByRenderAndByLayers) {
  FrameDriver driver;
  for (int layout = 0; layout < 16; ++layout)
    for (float t : {0.0f, 0.25f, 1.0f}) {
      TestProducer p;
      p.has_M = layout & 1;
      p.has_K = layout & 2;
      p.half_A = layout & 4;
      p.float_A = (layout & 8) && !p.half_A;
      p.fuse = (layout & 8) && p.half_A;
      Image I;
      ASSERT_TRUE(driver.render(p, VirtualLight{}, t, &I));
      FrameLayers L;
      ASSERT_TRUE(driver.render_layers(p, VirtualLight{}, t, &L));
      ASSERT_EQ(I.width, p.w);
      ASSERT_EQ(I.height, p.h);
      ASSERT_EQ(L.I.width, p.w);
      const size_t n = size_t(p.w) * p.h;
      for (size_t px = 0; px < n; ++px) {
        EXPECT_FLOAT_EQ(L.M.pixels[px], p.has_M ? p.M_at(px) : 1.0f);
        EXPECT_FLOAT_EQ(L.K.pixels[px], p.has_K ? p.K_at(px) : 1.0f);
        for (int c = 0; c < 3; ++c) {
          const float want = p.expected(px, c, t);
          ASSERT_NEAR(I.pixels[3 * px + c], want, 1e-5f) << layout << " t " << t << " px " << px;
          ASSERT_NEAR(L.I.pixels[3 * px + c], want, 1e-5f) << layout << " t " << t;
          EXPECT_FLOAT_EQ(L.S.pixels[3 * px + c], p.S_at(px, c));
        }
      }
      // The fused pass is used where it can be: A binary16 or none, and something to apply.
      if (p.fuse && t > 0) {
        EXPECT_GT(p.fused_calls, 0) << layout;
      }
    }
}

TEST(FrameDriver, LayersReuseTheirBuffersAndFollowAChangedAmbient) {
  FrameDriver driver;
  TestProducer p;
  p.float_A = true;
  FrameLayers L;
  ASSERT_TRUE(driver.render_layers(p, VirtualLight{}, 0.5, &L));
  const float* S = L.S.pixels.data();
  const float* A = L.A.pixels.data();
  ASSERT_TRUE(driver.render_layers(p, VirtualLight{}, 0.5, &L));
  EXPECT_EQ(L.S.pixels.data(), S);  // nothing reallocated at the same size
  EXPECT_EQ(L.A.pixels.data(), A);
  // A new ambient source is written again; none gives A = 0.
  p.float_A = false;
  ASSERT_TRUE(driver.render_layers(p, VirtualLight{}, 0.5, &L));
  for (float a : L.A.pixels) ASSERT_EQ(a, 0.0f);
  EXPECT_NEAR(L.I.pixels[0], 0.5f * p.S_at(0, 0), 1e-6f);
  // One FrameLayers shared by two drivers whose producers have different ambient views: each
  // frame shows its own A (the cache is kept in the layers, not in a driver).
  FrameDriver other;
  TestProducer q;
  q.float_A = true;
  q.a_scale = 2.0f;
  p.float_A = true;
  for (int round = 0; round < 2; ++round) {
    ASSERT_TRUE(driver.render_layers(p, VirtualLight{}, 0.5, &L));
    EXPECT_FLOAT_EQ(L.A.pixels[5], p.A_float[5]);
    ASSERT_TRUE(other.render_layers(q, VirtualLight{}, 0.5, &L));
    EXPECT_FLOAT_EQ(L.A.pixels[5], q.A_float[5]);
    EXPECT_NE(p.A_float[5], q.A_float[5]);
  }
}

}  // namespace
}  // namespace vlight::lightfield
