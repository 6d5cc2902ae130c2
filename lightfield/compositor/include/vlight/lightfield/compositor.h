// The compositor, one per-pixel kernel for every mode (DESIGN.md "Compositor"):
//   Eq. 1 (extended with the spot mask K):  I = (1 - t) * M * K * S + t * A
// and Eq. 2, the shadow image of a filmed real object. Scene-linear float, parallel (oneTBB).
// The display transform that shows the result is colour's (display.h).
#pragma once

#include <cstddef>
#include <cstdint>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"

namespace vlight::lightfield {

// The layers a mode produces and the compositor consumes. Null M or K means 1 everywhere;
// null A means 0. S and A have 3 channels; M and K one float per pixel.
struct Layers {
  int width = 0;
  int height = 0;
  const float* S = nullptr;
  const float* M = nullptr;
  const float* K = nullptr;
  const float* A = nullptr;
};

// Eq. 1, the one definition every path uses (the relighter's rows, its layers, the modes), on
// `pixels` pixels: out = (1 - t) * M * K * S + t * A. M, K one float per pixel (null = 1); S,
// A interleaved RGB, A float or binary16 (null = 0). `out` may be S. Non-finite results give
// 0.
void composite_span(const float* S, const float* M, const float* K, const uint16_t* A, float t,
                    size_t pixels, float* out);
void composite_span(const float* S, const float* M, const float* K, const float* A, float t,
                    size_t pixels, float* out);

// Eq. 1's layers other than S for a span of pixels, for a producer that applies Eq. 1 as it
// writes S (the blend kernel's fused epilogue): M, K one float per pixel (null = 1), A
// interleaved RGB binary16 (null = 0), each pointing at the span's first pixel.
struct Eq1Layers {
  const float* M = nullptr;
  const float* K = nullptr;
  const uint16_t* A = nullptr;
  float t = 0.0f;
};

// Eq. 1 on whole layers into `out` (width * height * 3 floats), in parallel. t in [0, 1].
void composite(const Layers& layers, double t, float* out);

// Eq. 2: Ml = M0 for l < t1; M0 + (1 - M0)(l - t1)/(t2 - t1) for t1 <= l < t2; 1 for l >= t2.
// Requires 0 <= t1 < t2, 0 <= M0 <= 1.
float shadow_factor(float l, float t1, float t2, float m0);
// Applies Eq. 2 to `count` brightness values.
void shadow_image(const float* brightness, size_t count, float t1, float t2, float m0, float* out);

}  // namespace vlight::lightfield
