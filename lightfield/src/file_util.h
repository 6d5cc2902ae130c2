// File-system helpers for atomic writes (private to lightfield).
#pragma once

#include <filesystem>
#include <string>

namespace vlight::lightfield::detail {

// "dir/.name.tmp-PID-N.ext": a unique sibling of `file`, keeping its extension.
std::filesystem::path temporary_sibling(const std::filesystem::path& file);
// fsync a file or directory; returns false on failure.
bool fsync_path(const std::filesystem::path& path);

}  // namespace vlight::lightfield::detail
