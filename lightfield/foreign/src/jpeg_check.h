// A JPEG's compressed data, checked whole: OpenImageIO's reader passes libjpeg's warnings by, so
// a photograph truncated or with scrambled bytes decodes "successfully", the lost part grey.
#pragma once

#include <filesystem>

#include "vlight/lightfield/expected.h"

namespace vlight::lightfield {

// Decodes `file` at 1/8 scale (every entropy-coded segment is still read, most of the inverse
// DCT skipped) and fails, naming the file and libjpeg's message, on an error or a warning that
// means lost data: premature end of file or of a data segment, extraneous or corrupt data,
// a restart-marker resync. Other warnings (an unknown JFIF revision, ...) pass.
Status check_jpeg_data(const std::filesystem::path& file);

}  // namespace vlight::lightfield
