// Every limit vlight enforces on outside input, in one place.
#pragma once

#include <cstdint>

namespace vlight {

inline constexpr int64_t kMaxImagePixels = int64_t{1} << 27;  // 134 M pixels (e.g. 16k x 8k)
inline constexpr int kMaxImageDimension = 1 << 16;
inline constexpr int kMaxLights = 100000;  // lights in one package
inline constexpr int kMaxWeights = 256;    // lights one whole-image weighting may blend (kernel)
inline constexpr int kMaxK = 64;           // neighbours one method may blend
inline constexpr int64_t kMaxManifestBytes = int64_t{64} << 20;  // 64 MiB of JSON
inline constexpr int kMaxPathRows = 1000000;                     // poses in one flashlight path CSV
inline constexpr int64_t kMaxPathBytes = int64_t{128} << 20;     // 128 MiB of pose CSV
inline constexpr double kMaxCoordinateM = 1e6;      // |coordinate| of a light or object, metres
inline constexpr int kMaxJsonDepth = 64;            // nesting of manifest / plan / scene JSON
inline constexpr int kMaxContactSheetFrames = 256;  // frames shown on a contact sheet

}  // namespace vlight
