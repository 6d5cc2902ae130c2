#include "vlight/interop/rti_formats.h"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <vector>

#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/limits.h"

namespace vlight::interop {
namespace fs = std::filesystem;
using lightfield::FitSpace;
using lightfield::FittedModel;
using lightfield::HalfImage;
using lightfield::ModelSpec;

static_assert(std::endian::native == std::endian::little,
              "the .rti format stores little-endian floats; add byte swapping for this target");

const char* to_string(PtmFormat format) { return format == PtmFormat::kLrgb ? "lrgb" : "rgb"; }

namespace {

constexpr int kPtmTerms = 6;

// Per-term 8-bit quantisation over all pixels and channels.
struct Quantizer {
  float lo = 0, hi = 0;
  void add(float v) {
    lo = std::min(lo, v);
    hi = std::max(hi, v);
  }
};

std::vector<float> plane_floats(const HalfImage& plane) {
  std::vector<float> f(plane.pixels.size());
  for (size_t i = 0; i < f.size(); ++i) f[i] = lightfield::half_to_float(plane.pixels[i]);
  return f;
}

Status check_model(const fs::path& file, const FittedModel& model, ModelSpec::Basis basis) {
  const std::string f = file.string();
  if (model.spec.basis != basis)
    return Error{f + ": the model is " + model.spec.name() + ", not " +
                 (basis == ModelSpec::Basis::kPtm ? "ptm" : "hsh:N")};
  if (model.space != FitSpace::kDisplay)
    return Error{f + ": RTI files hold display-referred values: fit with --fit-space display"};
  if (int(model.planes.size()) != model.spec.terms() || model.width <= 0 || model.height <= 0)
    return Error{f + ": the model is empty"};
  return {};
}

Status write_bytes(const fs::path& file, const std::string& header,
                   const std::vector<uint8_t>& body) {
  std::string all = header;
  all.append(reinterpret_cast<const char*>(body.data()), body.size());
  return lightfield::write_file_atomic(file, all);
}

uint8_t quantize(float v, float scale, float offset) {
  const float q = std::nearbyint(v / scale + offset);
  if (!std::isfinite(q)) return 0;
  return uint8_t(std::clamp(q, 0.0f, 255.0f));
}

// A directions set spread over the hemisphere (to elevation 15 degrees), for weighting the
// LRGB chromaticity: the colour that best explains each pixel under the lights a viewer uses.
std::vector<double> ptm_hemisphere_gram() {
  std::vector<double> g(kPtmTerms * kPtmTerms, 0.0);
  ModelSpec ptm;
  ptm.basis = ModelSpec::Basis::kPtm;
  double b[lightfield::kMaxModelTerms];
  for (int i = 0; i < 12; ++i) {
    const double theta = (i + 0.5) / 12 * (75.0 * M_PI / 180.0);
    const int rings = std::max(1, int(std::lround(48 * std::sin(theta))));
    for (int j = 0; j < rings; ++j) {
      const double phi = 2 * M_PI * (j + 0.5) / rings;
      lightfield::basis_values(
          ptm, {std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta)},
          b);
      const double w = std::sin(theta) / rings;  // solid angle of the cell
      for (int p = 0; p < kPtmTerms; ++p)
        for (int q = 0; q < kPtmTerms; ++q) g[p * kPtmTerms + q] += w * b[p] * b[q];
    }
  }
  return g;
}

}  // namespace

Status write_ptm(const fs::path& file, const FittedModel& model, PtmFormat format) {
  if (Status s = check_model(file, model, ModelSpec::Basis::kPtm); !s) return s;
  const int w = model.width, h = model.height;
  const size_t pixels = size_t(w) * h;
  std::vector<std::vector<float>> c(kPtmTerms);  // display units (1 = white), RGB interleaved
  for (int m = 0; m < kPtmTerms; ++m) c[m] = plane_floats(model.planes[m]);

  // Coefficient blocks in 0..255 units: RGB has three, LRGB one plus the colour block.
  const int blocks = format == PtmFormat::kRgb ? 3 : 1;
  std::vector<float> coeff(size_t(blocks) * pixels * kPtmTerms);
  std::vector<uint8_t> rgb;
  if (format == PtmFormat::kRgb) {
    for (int b = 0; b < 3; ++b)
      for (size_t p = 0; p < pixels; ++p)
        for (int m = 0; m < kPtmTerms; ++m)
          coeff[(size_t(b) * pixels + p) * kPtmTerms + m] = 255.0f * c[m][p * 3 + b];
  } else {
    // Luminance a = the channels' mean polynomial; chromaticity k_ch = <a, c_ch> / <a, a>
    // under the hemisphere Gram matrix; stored as k / max(k) with the polynomial times max(k).
    static const std::vector<double> G = ptm_hemisphere_gram();
    rgb.resize(pixels * 3);
    for (size_t p = 0; p < pixels; ++p) {
      double a[kPtmTerms], ch[3][kPtmTerms];
      for (int m = 0; m < kPtmTerms; ++m) {
        for (int k = 0; k < 3; ++k) ch[k][m] = c[m][p * 3 + k];
        a[m] = (ch[0][m] + ch[1][m] + ch[2][m]) / 3.0;
      }
      auto dot = [&](const double* x, const double* y) {
        double s = 0;
        for (int i = 0; i < kPtmTerms; ++i)
          for (int j = 0; j < kPtmTerms; ++j) s += x[i] * G[i * kPtmTerms + j] * y[j];
        return s;
      };
      const double aa = dot(a, a);
      double k[3] = {0, 0, 0};
      if (aa > 1e-12)
        for (int i = 0; i < 3; ++i) k[i] = std::max(0.0, dot(a, ch[i]) / aa);
      const double kmax = std::max({k[0], k[1], k[2]});
      for (int i = 0; i < 3; ++i)
        rgb[p * 3 + i] = kmax > 0 ? uint8_t(std::lround(255.0 * k[i] / kmax)) : 0;
      for (int m = 0; m < kPtmTerms; ++m)
        coeff[p * kPtmTerms + m] = kmax > 0 ? float(255.0 * kmax * a[m]) : 0.0f;
    }
  }
  Quantizer q[kPtmTerms];
  for (size_t i = 0; i < coeff.size(); ++i) q[i % kPtmTerms].add(coeff[i]);
  float scale[kPtmTerms];
  long bias[kPtmTerms];
  for (int m = 0; m < kPtmTerms; ++m) {
    const float range = q[m].hi - q[m].lo;
    // 254 steps leave room for the integer bias's rounding; a constant term still needs a step.
    scale[m] = range > 1e-6f * std::max(1.0f, std::abs(q[m].hi))
                   ? range / 254.0f
                   : std::max(std::abs(q[m].lo), 1e-3f) / 127.0f;
    bias[m] = std::lround(-q[m].lo / scale[m]);
  }
  std::vector<uint8_t> body(coeff.size() + rgb.size());
  // Rows bottom to top.
  for (int b = 0; b < blocks; ++b)
    for (int y = 0; y < h; ++y) {
      const size_t src_row = size_t(h - 1 - y) * w, dst_row = size_t(y) * w;
      for (int x = 0; x < w; ++x)
        for (int m = 0; m < kPtmTerms; ++m)
          body[(size_t(b) * pixels + dst_row + x) * kPtmTerms + m] = quantize(
              coeff[(size_t(b) * pixels + src_row + x) * kPtmTerms + m], scale[m], float(bias[m]));
    }
  uint8_t* color = body.data() + coeff.size();
  for (int y = 0; y < h && !rgb.empty(); ++y)
    std::memcpy(color + size_t(y) * w * 3, rgb.data() + size_t(h - 1 - y) * w * 3, size_t(w) * 3);

  std::string header = "PTM_1.2\n";
  header += format == PtmFormat::kRgb ? "PTM_FORMAT_RGB\n" : "PTM_FORMAT_LRGB\n";
  header += std::to_string(w) + "\n" + std::to_string(h) + "\n";
  char buf[64];
  for (int m = 0; m < kPtmTerms; ++m) {
    std::snprintf(buf, sizeof(buf), m ? " %.9g" : "%.9g", double(scale[m]));
    header += buf;
  }
  header += "\n";
  for (int m = 0; m < kPtmTerms; ++m) {
    if (m) header += ' ';
    header += std::to_string(bias[m]);
  }
  header += "\n";
  return write_bytes(file, header, body);
}

Status write_hsh(const fs::path& file, const FittedModel& model) {
  if (Status s = check_model(file, model, ModelSpec::Basis::kHsh); !s) return s;
  const int w = model.width, h = model.height, t = model.spec.terms();
  const size_t pixels = size_t(w) * h;
  std::vector<std::vector<float>> c(t);
  std::vector<float> scale(t), bias(t);
  for (int m = 0; m < t; ++m) {
    c[m] = plane_floats(model.planes[m]);
    auto [lo, hi] = std::minmax_element(c[m].begin(), c[m].end());
    bias[m] = *lo;
    scale[m] = std::max(*hi - *lo, 1e-6f);
  }
  std::vector<uint8_t> body(pixels * 3 * t);
  for (size_t p = 0; p < pixels; ++p)
    for (int ch = 0; ch < 3; ++ch)
      for (int m = 0; m < t; ++m)
        body[(p * 3 + ch) * t + m] = quantize(c[m][p * 3 + ch] - bias[m], scale[m] / 255.0f, 0.0f);
  std::string header = "#HSH1.2\n3\n" + std::to_string(w) + " " + std::to_string(h) + " 3\n" +
                       std::to_string(t) + " 2 1\n";
  header.append(reinterpret_cast<const char*>(scale.data()), scale.size() * sizeof(float));
  header.append(reinterpret_cast<const char*>(bias.data()), bias.size() * sizeof(float));
  return write_bytes(file, header, body);
}

// ---- reading ----

namespace {

// A cursor over the header text of a file.
struct Cursor {
  std::string_view s;
  size_t pos = 0;
  bool at_end() const { return pos >= s.size(); }
  // The next line without its line ending ("\n" or "\r\n"); false at the end.
  bool line(std::string_view* out) {
    if (at_end()) return false;
    size_t e = s.find('\n', pos);
    if (e == std::string_view::npos) e = s.size();
    std::string_view l = s.substr(pos, e - pos);
    pos = std::min(s.size(), e + 1);
    while (!l.empty() && (l.back() == '\r' || l.back() == ' ' || l.back() == '\t'))
      l.remove_suffix(1);
    *out = l;
    return true;
  }
  // The next whitespace-separated token (spaces, tabs, CR, LF), at most 64 characters.
  bool token(std::string* out) {
    while (!at_end() && std::strchr(" \t\r\n", s[pos]) && s[pos] != '\0') ++pos;
    if (at_end()) return false;
    size_t b = pos;
    while (!at_end() && !std::strchr(" \t\r\n", s[pos]) && pos - b < 64) ++pos;
    if (pos - b >= 64) return false;
    *out = std::string(s.substr(b, pos - b));
    return true;
  }
  // After the last header token: spaces, tabs and CR up to one '\n', then the binary payload.
  bool end_of_header() {
    while (!at_end() && (s[pos] == ' ' || s[pos] == '\t' || s[pos] == '\r')) ++pos;
    if (at_end() || s[pos] != '\n') return false;
    ++pos;
    return true;
  }
};

bool parse_long(const std::string& t, long* v) {
  if (t.empty()) return false;
  char* end = nullptr;
  errno = 0;
  *v = std::strtol(t.c_str(), &end, 10);
  return *end == '\0' && errno == 0;
}

bool parse_float(const std::string& t, float* v) {
  if (t.empty()) return false;
  char* end = nullptr;
  *v = std::strtof(t.c_str(), &end);
  return *end == '\0' && std::isfinite(*v);
}

Status check_size(const std::string& name, long w, long h) {
  if (w <= 0 || h <= 0 || w > kMaxImageDimension || h > kMaxImageDimension ||
      int64_t(w) * h > kMaxImagePixels)
    return Error{name + ": size: " + std::to_string(w) + "x" + std::to_string(h) +
                 " is out of range (at most " + std::to_string(kMaxImagePixels) + " pixels)"};
  return {};
}

FittedModel empty_model(ModelSpec spec, int w, int h, const std::string& name) {
  FittedModel m;
  m.spec = spec;
  m.space = FitSpace::kDisplay;
  m.width = w;
  m.height = h;
  m.source = name;
  m.planes.resize(spec.terms());
  for (HalfImage& p : m.planes) {
    p.width = w;
    p.height = h;
    p.channels = 3;
    p.pixels.resize(size_t(w) * h * 3);
  }
  return m;
}

}  // namespace

Expected<FittedModel> parse_ptm(std::string_view bytes, const std::string& name) {
  Cursor c{bytes};
  std::string_view line;
  if (!c.line(&line) || line != "PTM_1.2")
    return Error{name + ": version: not a PTM_1.2 file (first line '" +
                 std::string(line.substr(0, 32)) + "')"};
  if (!c.line(&line)) return Error{name + ": format: missing"};
  PtmFormat format;
  if (line == "PTM_FORMAT_RGB")
    format = PtmFormat::kRgb;
  else if (line == "PTM_FORMAT_LRGB")
    format = PtmFormat::kLrgb;
  else
    return Error{name + ": format: '" + std::string(line.substr(0, 40)) +
                 "' is not supported (uncompressed PTM_FORMAT_RGB or PTM_FORMAT_LRGB)"};
  std::string tok;
  long w = 0, h = 0;
  if (!c.token(&tok) || !parse_long(tok, &w) || !c.token(&tok) || !parse_long(tok, &h))
    return Error{name + ": size: expected the width and height"};
  if (Status s = check_size(name, w, h); !s) return s.error();
  float scale[kPtmTerms];
  long bias[kPtmTerms];
  for (int m = 0; m < kPtmTerms; ++m)
    if (!c.token(&tok) || !parse_float(tok, &scale[m]))
      return Error{name + ": scale " + std::to_string(m) + ": expected a finite number"};
  for (int m = 0; m < kPtmTerms; ++m)
    if (!c.token(&tok) || !parse_long(tok, &bias[m]) || bias[m] < -(1L << 24) ||
        bias[m] > (1L << 24))
      return Error{name + ": bias " + std::to_string(m) + ": expected an integer in +-2^24"};
  // Coefficients must fit the half-float planes (display units; |a| <= 65504).
  for (int m = 0; m < kPtmTerms; ++m) {
    const double lo = double(scale[m]) * (0.0 - bias[m]) / 255,
                 hi = double(scale[m]) * (255.0 - bias[m]) / 255;
    if (std::max(std::abs(lo), std::abs(hi)) > 6e4)
      return Error{name + ": scale " + std::to_string(m) +
                   ": with its bias, coefficients out of range"};
  }
  if (!c.end_of_header()) return Error{name + ": header: expected a line break after the biases"};
  const size_t pixels = size_t(w) * size_t(h);
  const int blocks = format == PtmFormat::kRgb ? 3 : 1;
  const size_t need = pixels * (blocks * kPtmTerms + (format == PtmFormat::kLrgb ? 3 : 0));
  const size_t have = bytes.size() - c.pos;
  if (have < need)
    return Error{name + ": coefficients: truncated (" + std::to_string(have) + " bytes of " +
                 std::to_string(need) + ")"};
  const auto* data = reinterpret_cast<const uint8_t*>(bytes.data() + c.pos);
  ModelSpec spec;
  spec.basis = ModelSpec::Basis::kPtm;
  FittedModel model = empty_model(spec, int(w), int(h), name);
  for (int y = 0; y < h; ++y) {
    const size_t file_row = size_t(h - 1 - y) * w;  // rows bottom to top
    for (int x = 0; x < w; ++x) {
      const size_t fp = file_row + x, ip = size_t(y) * w + x;
      for (int m = 0; m < kPtmTerms; ++m)
        for (int ch = 0; ch < 3; ++ch) {
          float v;
          if (format == PtmFormat::kRgb) {
            const uint8_t b = data[(size_t(ch) * pixels + fp) * kPtmTerms + m];
            v = scale[m] * float(long(b) - bias[m]) / 255.0f;
          } else {
            const uint8_t b = data[fp * kPtmTerms + m];
            const uint8_t k = data[pixels * kPtmTerms + fp * 3 + ch];
            v = scale[m] * float(long(b) - bias[m]) / 255.0f * (float(k) / 255.0f);
          }
          model.planes[m].pixels[ip * 3 + ch] =
              lightfield::float_to_half(std::isfinite(v) ? v : 0.0f);
        }
    }
  }
  return model;
}

Expected<FittedModel> parse_hsh(std::string_view bytes, const std::string& name) {
  Cursor c{bytes};
  std::string_view line;
  if (!c.line(&line) || line != "#HSH1.2")
    return Error{name + ": version: not an #HSH1.2 file (first line '" +
                 std::string(line.substr(0, 32)) + "')"};
  // Further comment lines, then three header lines.
  std::string_view fields[3];
  for (int i = 0; i < 3;) {
    if (!c.line(&line)) return Error{name + ": header: ends early"};
    if (!line.empty() && line[0] == '#') continue;
    fields[i++] = line;
  }
  auto numbers = [](std::string_view l, int n, long* out) {
    Cursor lc{l};
    std::string tok;
    for (int i = 0; i < n; ++i)
      if (!lc.token(&tok) || !parse_long(tok, &out[i])) return false;
    return !lc.token(&tok);
  };
  long type = 0, size[3], terms[3];
  if (!numbers(fields[0], 1, &type)) return Error{name + ": file type: expected a number"};
  if (type != 3)
    return Error{name + ": file type: " + std::to_string(type) + " is not supported (3 = HSH)"};
  if (!numbers(fields[1], 3, size)) return Error{name + ": size: expected 'width height bands'"};
  if (Status s = check_size(name, size[0], size[1]); !s) return s.error();
  if (size[2] != 3) return Error{name + ": bands: " + std::to_string(size[2]) + " (only 3, RGB)"};
  if (!numbers(fields[2], 3, terms))
    return Error{name + ": basis: expected 'terms basis_type element_size'"};
  if (terms[0] != 4 && terms[0] != 9 && terms[0] != 16)
    return Error{name + ": terms: " + std::to_string(terms[0]) +
                 " (HSH of order 2, 3, 4: 4, 9, 16)"};
  if (terms[2] != 1)
    return Error{name + ": element size: " + std::to_string(terms[2]) + " (only 1 byte)"};
  const int t = int(terms[0]);
  const int w = int(size[0]), h = int(size[1]);
  if (bytes.size() - c.pos < size_t(2 * t) * sizeof(float))
    return Error{name + ": scale and bias: truncated"};
  std::vector<float> scale(t), bias(t);
  std::memcpy(scale.data(), bytes.data() + c.pos, t * sizeof(float));
  std::memcpy(bias.data(), bytes.data() + c.pos + t * sizeof(float), t * sizeof(float));
  c.pos += 2 * t * sizeof(float);
  for (int m = 0; m < t; ++m)
    if (!std::isfinite(scale[m]) || !std::isfinite(bias[m]) ||
        std::abs(scale[m]) + std::abs(bias[m]) > 6e4f)  // coefficients must fit half floats
      return Error{name + ": scale and bias " + std::to_string(m) +
                   ": not a finite number in range"};
  const size_t pixels = size_t(w) * h, need = pixels * 3 * t, have = bytes.size() - c.pos;
  if (have < need)
    return Error{name + ": coefficients: truncated (" + std::to_string(have) + " bytes of " +
                 std::to_string(need) + ")"};
  ModelSpec spec;
  spec.basis = ModelSpec::Basis::kHsh;
  spec.order = t == 4 ? 2 : t == 9 ? 3 : 4;
  FittedModel model = empty_model(spec, w, h, name);
  const auto* data = reinterpret_cast<const uint8_t*>(bytes.data() + c.pos);
  for (size_t p = 0; p < pixels; ++p)
    for (int ch = 0; ch < 3; ++ch)
      for (int m = 0; m < t; ++m) {
        const float v = float(data[(p * 3 + ch) * t + m]) / 255.0f * scale[m] + bias[m];
        model.planes[m].pixels[p * 3 + ch] = lightfield::float_to_half(v);
      }
  return model;
}

namespace {

// The first `n` bytes of a file (fewer if it is shorter).
Expected<std::string> read_prefix(const fs::path& file, size_t n) {
  std::ifstream in(file, std::ios::binary);
  if (!in) return Error{file.string() + ": cannot be opened"};
  std::string s(n, '\0');
  in.read(s.data(), std::streamsize(n));
  s.resize(size_t(in.gcount()));
  return s;
}

}  // namespace

bool is_rti_model_file(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return false;
  auto head = read_prefix(file, 8);
  return head && (head->rfind("PTM_1.2", 0) == 0 || head->rfind("#HSH1.2", 0) == 0);
}

Expected<FittedModel> read_any_model(const fs::path& file) {
  std::string ext = file.extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  if (is_rti_model_file(file) || ext == ".ptm" || ext == ".rti") return read_rti_model(file);
  return lightfield::read_model_exr(file);
}

Expected<FittedModel> read_rti_model(const fs::path& file) {
  const std::string name = file.string();
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return Error{name + ": no such file"};
  const uint64_t size = fs::file_size(file, ec);
  if (ec) return Error{name + ": cannot be read: " + ec.message()};
  // The largest legal file: the pixel limit times 48 bytes (HSH order 4) plus a header.
  const uint64_t max_bytes = uint64_t(kMaxImagePixels) * 48 + (1 << 20);
  if (size > max_bytes) return Error{name + ": larger than any model vlight reads"};
  auto bytes = read_prefix(file, size_t(size));
  if (!bytes) return bytes.error();
  if (bytes->rfind("PTM_1.2", 0) == 0) return parse_ptm(*bytes, name);
  if (bytes->rfind("#HSH1.2", 0) == 0) return parse_hsh(*bytes, name);
  if (bytes->rfind("PTM_", 0) == 0) return Error{name + ": version: only PTM_1.2 files are read"};
  return Error{name + ": not a PTM (PTM_1.2) or HSH (#HSH1.2) file"};
}

}  // namespace vlight::interop
