// Small file helpers shared by the capture sources (private).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include "vlight/lightfield/expected.h"

namespace vlight::capture::detail {

// Reads a whole file, refusing one larger than `max_bytes`. Errors name the file.
Expected<std::string> read_text_file(const std::filesystem::path& file, int64_t max_bytes);

// Writes `content` to a temporary sibling, fsyncs it and renames it over `file`, so an existing
// file is replaced whole or not at all.
Status write_file_atomic(const std::filesystem::path& file, const std::string& content);

}  // namespace vlight::capture::detail
