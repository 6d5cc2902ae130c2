// Image quality metrics of a prediction against a reference, both scene-linear RGB of one size.
//
// Display-referred values use the IEC sRGB curve (lightfield::srgb_encode) and 8-bit rounding,
// independent of $OCIO and of the display transform, so that reports are reproducible:
//   code(x) = floor(255 * srgb_encode(min(x, 1)) + 0.5), computed in double from the float
//   srgb_encode value; x <= 0 and non-finite x give 0.
// (A 16384-entry table plus 255 exact thresholds gives this code without calling srgb_encode per
// pixel; the result is bit-identical to the formula.)
//
// Conventions shared by all functions:
// - Non-finite input values (NaN, +-inf) count as 0; no function returns NaN for valid sizes.
// - Colour channels: the first 3 when the image has 3 or more channels, else channel 0. Further
//   channels (alpha) are ignored by every metric.
// - PSNR is capped at kIdenticalDb: identical images (MSE 0) report exactly kIdenticalDb, and a
//   difference too small to lower the PSNR under the cap reports kIdenticalDb too. The cap keeps
//   values finite for JSON reports.
// - Results are deterministic: reductions run in fixed blocks summed in a fixed order, so they do
//   not depend on the number of threads.
// - compare() checks its inputs; the single-metric functions expect two non-empty images of one
//   size and channel count and return NaN otherwise (the only NaN they give).
#pragma once

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"

namespace vlight::eval {

// PSNR reported for identical images, and the cap of every PSNR (JSON has no infinity).
inline constexpr double kIdenticalDb = 100.0;

// SSIM window: 11x11 Gaussian, sigma 1.5. An image smaller than 11 pixels in either dimension
// uses the largest odd window that fits (min(width, height), minus 1 when even; 1 for a 1-pixel
// image), with the same sigma 1.5, truncated and renormalised to that window.
inline constexpr int kSsimWindow = 11;
inline constexpr double kSsimSigma = 1.5;

struct Quality {
  double psnr_srgb8_db = 0;   // PSNR on 8-bit sRGB values, peak 255
  double psnr_linear_db = 0;  // PSNR on scene-linear values (not clamped), peak 1
  // SSIM of luminance Y = 0.2126 R + 0.7152 G + 0.0722 B of the 8-bit sRGB code values (0..255,
  // not re-rounded), Gaussian window (kSsimWindow, kSsimSigma), K1 = 0.01, K2 = 0.03, L = 255
  // (Wang et al. 2004), mean over the valid (fully inside) windows. 1 for identical images.
  double ssim = 0;
};

// All three metrics, sharing the 8-bit conversion. Errors when either image is empty or
// malformed (pixels.size() != width * height * channels), or when the sizes or channel counts
// differ; the message names both sizes.
Expected<Quality> compare(const lightfield::Image& predicted, const lightfield::Image& reference);

double psnr_srgb8(const lightfield::Image& predicted, const lightfield::Image& reference);
double psnr_linear(const lightfield::Image& predicted, const lightfield::Image& reference);
double ssim_luminance(const lightfield::Image& predicted, const lightfield::Image& reference);

// Mean absolute difference of two frames' 8-bit sRGB values, 0..255, over the colour channels:
// the frame-to-frame change used by the stability measure.
double mean_abs_change_srgb8(const lightfield::Image& a, const lightfield::Image& b);

// Ghosts (issue 13): the share of pixels, 0..1, that the prediction shows partly dark where the
// truth is not. `lit` and `dark` are each pixel's brightest and darkest luminance over the
// captured images nearest the query: where dark < lit / 2 a neighbour shadows the pixel and
// another lights it (a contested pixel). On a contested pixel, with a = (Y - dark) / (lit - dark)
// the position of a luminance between the two, a ghost is a prediction with a in [0.25, 0.75]
// (a half shadow: a cross-fade of a lit and a shadowed capture) where the truth has a <= 0.15 or
// >= 0.85 (fully shadowed or fully lit). NaN for images of different sizes.
double ghost_share(const lightfield::Image& predicted, const lightfield::Image& reference,
                   const lightfield::Image& lit, const lightfield::Image& dark);
// A luminance image (1 channel) of an RGB image, for ghost_share's lit and dark.
lightfield::Image luminance(const lightfield::Image& rgb);

}  // namespace vlight::eval
