// OpenEXR files read and written with OpenEXR itself (not OpenImageIO, which every command would
// then pay ~0.5 s and 130 MB to load: issue 14). Packages, models and layered frames are all
// EXR; other formats go through image.h's foreign path.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"

namespace vlight::lightfield {

// The first four bytes of every OpenEXR file.
bool has_exr_magic(const void* data, size_t size);
bool is_exr_file(const std::filesystem::path& file);

struct ExrHeader {
  int width = 0, height = 0;  // of the data window
  // In OpenImageIO's order, so that files read as they did through it: by layer ("S.R" before
  // "T.R"), then R, G, B, A, then the rest by name ("channel4"); a one-channel image is "Y".
  std::vector<std::string> channels;
  std::map<std::string, std::string> strings;  // the header's string attributes
  // EXIF-like attributes where the file has them (expTime, aperture, isoSpeed), else 0.
  double exposure_time_s = 0, f_number = 0, iso = 0;
};

// The header of the EXR in `data` (the whole file); `name` names it in errors.
Expected<ExrHeader> decode_exr_header(const std::string& name, const void* data, size_t size);
Expected<ExrHeader> read_exr_header(const std::filesystem::path& file);

enum class ExrType { kHalf, kFloat };

// The channels `names` (in that order, interleaved per pixel) of the EXR in `data`, converted
// to `type` (out: uint16_t half bits or float, width x height x names.size()). A name the file
// lacks is an error.
Status decode_exr_pixels(const std::string& name, const void* data, size_t size,
                         const ExrHeader& header, const std::vector<std::string>& names,
                         ExrType type, void* out);

// Encodes width x height pixels of `names.size()` interleaved channels at `data` (`data_type`)
// as ZIP-compressed EXR channels of `file_type`, with the string attributes, and writes it with
// every write checked (write_bytes_atomic): an existing file is replaced whole or not at all.
// No time stamp: the same pixels give the same bytes.
Status write_exr_channels(const std::filesystem::path& file, int width, int height,
                          const std::vector<std::string>& names, ExrType data_type,
                          const void* data, ExrType file_type,
                          const std::map<std::string, std::string>& strings = {},
                          bool sync = false);

// The header as read_image_header gives it (format "openexr").
ImageHeader to_image_header(const ExrHeader& header);

// OpenImageIO's names for n interleaved channels: Y; R G; R G B; R G B A; then channel4, ...
std::vector<std::string> default_channel_names(int channels);

}  // namespace vlight::lightfield
