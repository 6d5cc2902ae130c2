// The blend kernel: a weighted sum of k half-float images into scene-linear float, with one
// weight per image and channel (RGB weights fold in each light's intensity). Vectorised
// (AVX2 + F16C when the CPU has them, chosen once at start-up; portable code otherwise);
// allocates nothing.
#pragma once

#include <cstddef>
#include <cstdint>

#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/limits.h"

namespace vlight::lightfield {

inline constexpr int kBlendChannels = 3;
inline constexpr int kMaxBlendInputs = kMaxWeights + 8;  // every weight's image, with room

struct BlendInput {
  const uint16_t* pixels = nullptr;  // interleaved RGB binary16, same layout for every input
  float weight[kBlendChannels] = {0, 0, 0};
};

// out[j] = sum_i inputs[i].weight[j % 3] * half_to_float(inputs[i].pixels[j]) for
// j in [begin, end), begin and end multiples of 3. `count` may be 0 (out = 0). With `eq1`,
// the rest of Eq. 1 is applied as the sums are written (one pass: compositor.h's Eq1Layers,
// its pointers at the span's first pixel).
void blend_span(const BlendInput* inputs, int count, size_t begin, size_t end, float* out,
                const Eq1Layers* eq1 = nullptr);

// Light-space planes of 8-bit codes (light_space.cpp's compressed models): a plane's value is
// offset + scale * code, per channel, the scale folded into the weight and the offsets into one
// bias per channel.
struct BlendInput8 {
  const uint8_t* codes = nullptr;  // interleaved RGB, same layout for every input
  float weight[kBlendChannels] = {0, 0, 0};
};
// What follows the sum, per value: v = scale[j % 3] * f(max(sum, 0)), f the display decode from
// a table of `segments` + 2 entries of srgb_decode at i / segments (linear interpolation; values
// at or above 1 through `exact`), or the identity when `table` is null.
struct BlendEpilogue {
  const float* table = nullptr;
  int segments = 0;
  float (*exact)(float) = nullptr;
  // The table is srgb_decode's: the AVX2 path evaluates the curve itself (detail/srgb_avx2.h,
  // no gathers; within 3e-7 of the table's values).
  bool srgb = false;
  float scale[kBlendChannels] = {1, 1, 1};
};
// out[j] = epilogue(bias[j % 3] + sum_i inputs[i].weight[j % 3] * inputs[i].codes[j]) for j in
// [begin, end) (multiples of 3), then Eq. 1 with `eq1` as blend_span. Allocates nothing. The
// AVX2 path sums in fixed point (two planes per vpmaddwd): the weights of channel c rounded to
// 1 / f_c, f_c = min(32767 / max_i |w_ic|, 2.1e9 / (255 sum_i |w_ic|)), so the sum before the
// epilogue is off by at most 255 count / (2 f_c) (25 planes of like weights: 3.8e-4 of the
// largest term).
void blend_span_u8(const BlendInput8* inputs, int count, const float bias[kBlendChannels],
                   const BlendEpilogue& epilogue, size_t begin, size_t end, float* out,
                   const Eq1Layers* eq1 = nullptr);

// The whole image of `elements` values (width * height * 3), in parallel (oneTBB).
void blend(const BlendInput* inputs, int count, size_t elements, float* out);

// Which implementation blend_span uses on this CPU: "avx2+f16c" or "portable".
const char* blend_implementation();

}  // namespace vlight::lightfield
