// Multi-layer OpenEXR: the compositor's layers S, M, K, A and I of one frame as named channel
// groups (S.R, S.G, S.B, M.Y, K.Y, A.R, ..., I.B), the layout compositing applications read.
#pragma once

#include <filesystem>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::interop {

// Half-float, ZIP, written to a temporary sibling and renamed into place.
Status write_layers_exr(const std::filesystem::path& file, const lightfield::FrameLayers& layers);

}  // namespace vlight::interop
