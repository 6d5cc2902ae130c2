// RTI model files that RTIViewer-family viewers open: PTM (".ptm", "PTM_1.2", uncompressed
// PTM_FORMAT_LRGB and PTM_FORMAT_RGB; Malzbender et al. / HP Labs format 1.2) and HSH (".rti",
// "#HSH1.2", RTIBuilder's hemispherical-harmonics file), read as and written from a
// lightfield::FittedModel fitted in the display space.
//
// Layouts, as the open implementations read and write them (cceh/rti ptmlib.c, RTIViewer):
// - PTM: text header (version, format, width height, 6 scales, 6 integer biases), then binary
//   blocks with rows bottom to top; coefficient a_m = scale_m * (byte - bias_m), in 0..255
//   units. RGB: three blocks (R, G, B) of 6 bytes per pixel. LRGB: one block of 6 luminance
//   bytes per pixel, then one of R, G, B bytes; pixel = (L / 255) * rgb.
// - HSH: text header ("#HSH1.2", comment lines starting with '#', then "3" (the HSH type),
//   "width height 3", "terms 2 1"), little-endian float scale[terms] and bias[terms], then rows
//   top to bottom, per pixel R terms, G terms, B terms; value = byte / 255 * scale + bias,
//   in 0..1 units.
#pragma once

#include <filesystem>
#include <string>
#include <string_view>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/reflectance_model.h"

namespace vlight::interop {

enum class PtmFormat { kLrgb, kRgb };
const char* to_string(PtmFormat format);  // "lrgb", "rgb"

// The model must be a display-space PTM (write_ptm) or HSH (write_hsh) model. Quantised to
// 8 bits per coefficient with one scale and bias per term over the whole image. LRGB keeps one
// chromaticity per pixel (the fit's colour, weighted over the hemisphere).
Status write_ptm(const std::filesystem::path& file, const lightfield::FittedModel& model,
                 PtmFormat format);
Status write_hsh(const std::filesystem::path& file, const lightfield::FittedModel& model);

// Parse a whole file's bytes; `name` is used in messages. Every field is checked (format,
// sizes within kMaxImagePixels, finite scales, payload length).
Expected<lightfield::FittedModel> parse_ptm(std::string_view bytes, const std::string& name);
Expected<lightfield::FittedModel> parse_hsh(std::string_view bytes, const std::string& name);

// Reads a .ptm or .rti file (told apart by its first line, not its name).
Expected<lightfield::FittedModel> read_rti_model(const std::filesystem::path& file);
// True when the file starts like a PTM or HSH file.
bool is_rti_model_file(const std::filesystem::path& file);
// Any model file vlight reads: a .ptm or .rti (by its first line, or by its name when the
// first line is not one vlight reads: its error is the RTI reader's, e.g. "only PTM_1.2"),
// else a vlight model EXR.
Expected<lightfield::FittedModel> read_any_model(const std::filesystem::path& file);

}  // namespace vlight::interop
