#include "vlight/lightfield/exr_file.h"

#include <Imath/half.h>
#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFloatAttribute.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/ImfStringAttribute.h>
#include <libdeflate.h>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include <algorithm>
#include <cstring>
#include <fstream>
#include <map>
#include <stdexcept>
#include <tuple>

#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/limits.h"

namespace vlight::lightfield {
namespace fs = std::filesystem;

namespace {

// The first line of an exception's message (OpenEXR's carry the file name; ours adds it).
std::string first_line(const std::exception& e) {
  std::string m = e.what();
  m = m.substr(0, m.find('\n'));
  return m.empty() ? "unknown error" : m;
}

// An EXR in memory, for Imf::InputFile: memory-mapped reads hand out pointers into it.
class MemoryIStream final : public Imf::IStream {
 public:
  MemoryIStream(const std::string& name, const void* data, size_t size)
      : Imf::IStream(name.c_str()), data_(static_cast<const char*>(data)), size_(size) {}
  bool isMemoryMapped() const override { return true; }
  char* readMemoryMapped(int n) override {
    take(n);
    return const_cast<char*>(data_ + pos_ - size_t(n));
  }
  bool read(char c[], int n) override {
    take(n);
    std::memcpy(c, data_ + pos_ - size_t(n), size_t(n));
    return pos_ < size_;
  }
  uint64_t tellg() override { return pos_; }
  void seekg(uint64_t pos) override { pos_ = size_t(std::min<uint64_t>(pos, size_)); }
  void clear() override {}

 private:
  void take(int n) {
    if (n < 0 || size_t(n) > size_ - pos_) throw std::runtime_error("unexpected end of file");
    pos_ += size_t(n);
  }
  const char* data_;
  size_t size_, pos_ = 0;
};

// An EXR being encoded, into memory (written to disk by write_bytes_atomic, every write checked).
class MemoryOStream final : public Imf::OStream {
 public:
  explicit MemoryOStream(const std::string& name) : Imf::OStream(name.c_str()) {}
  void write(const char c[], int n) override {
    if (pos_ + size_t(n) > bytes_.size()) bytes_.resize(pos_ + size_t(n));
    std::memcpy(bytes_.data() + pos_, c, size_t(n));
    pos_ += size_t(n);
  }
  uint64_t tellp() override { return pos_; }
  void seekp(uint64_t pos) override { pos_ = size_t(pos); }
  const std::vector<char>& bytes() const { return bytes_; }

 private:
  std::vector<char> bytes_;
  size_t pos_ = 0;
};

// OpenImageIO's channel order (exrinput.cpp): by layer, then R G B A, then by name.
int channel_rank(const std::string& suffix) {
  static const char* const order[] = {"R", "G", "B", "A"};
  for (int i = 0; i < 4; ++i)
    if (suffix == order[i]) return i;
  return 4;
}

ExrHeader header_of(const Imf::Header& h) {
  ExrHeader out;
  const Imath::Box2i dw = h.dataWindow();
  out.width = dw.max.x - dw.min.x + 1;
  out.height = dw.max.y - dw.min.y + 1;
  std::vector<std::tuple<std::string, int, std::string>> keys;
  for (auto c = h.channels().begin(); c != h.channels().end(); ++c) {
    const std::string name = c.name();
    const size_t dot = name.rfind('.');
    const std::string layer = dot == std::string::npos ? "" : name.substr(0, dot);
    keys.emplace_back(layer, channel_rank(name.substr(dot == std::string::npos ? 0 : dot + 1)),
                      name);
  }
  std::sort(keys.begin(), keys.end());
  for (const auto& k : keys) out.channels.push_back(std::get<2>(k));
  for (auto a = h.begin(); a != h.end(); ++a) {
    if (const auto* s = dynamic_cast<const Imf::StringAttribute*>(&a.attribute()))
      out.strings[a.name()] = s->value();
    else if (const auto* f = dynamic_cast<const Imf::FloatAttribute*>(&a.attribute())) {
      const std::string n = a.name();
      if (n == "expTime") out.exposure_time_s = f->value();
      if (n == "aperture") out.f_number = f->value();
      if (n == "isoSpeed") out.iso = f->value();
    }
  }
  return out;
}

Status check_size(const std::string& name, const ExrHeader& h) {
  if (h.width <= 0 || h.height <= 0 || h.width > kMaxImageDimension ||
      h.height > kMaxImageDimension || h.channels.empty() || h.channels.size() > 4096)
    return make_error(name, "",
                      "declared size " + std::to_string(h.width) + "x" + std::to_string(h.height) +
                          "x" + std::to_string(h.channels.size()) + " is out of range");
  return {};
}

// ---------------------------------------------------------------------------------------------
// The files vlight writes, decoded without OpenEXR's per-chunk machinery: single-part scanline
// EXRs, uncompressed, ZIPS or ZIP, whose wanted channels are HALF. The deflate streams go
// through libdeflate (about 3x zlib's inflate), then OpenEXR's predictor and byte interleave
// are undone here. Anything else, or anything inconsistent, returns false and OpenEXR decodes
// it (and names what is wrong).

struct Reader {
  const unsigned char* p;
  size_t size, at = 0;
  bool ok = true;
  template <class T>
  T get() {
    T v{};
    if (at > size || size - at < sizeof(T)) {
      ok = false;
      at = size;
      return v;
    }
    std::memcpy(&v, p + at, sizeof(T));
    at += sizeof(T);
    return v;
  }
  std::string name() {  // NUL-terminated, at most 255 bytes
    std::string n;
    while (at < size && p[at] != 0 && n.size() < 256) n += char(p[at++]);
    if (at >= size || n.size() >= 256) {
      ok = false;
      at = size;
      return n;
    }
    ++at;
    return n;
  }
};

struct FastChannel {
  std::string name;
  int type = 0;  // 0 UINT, 1 HALF, 2 FLOAT
};

// x[i] = x[i - 1] + x[i] - 128 (mod 256) for i >= 1: OpenEXR's ZIP predictor undone. A running
// byte sum, 16 bytes at a time with SSE2: an in-register prefix sum, then the carry, kept in a
// register (its last byte broadcast) rather than read back from the store.
void undo_predictor(unsigned char* x, size_t n) {
  if (n == 0) return;
  size_t i = 1;
#if defined(__SSE2__)
  const __m128i bias = _mm_set1_epi8(char(-128));
  __m128i carry = _mm_set1_epi8(char(x[0]));
  for (; i + 16 <= n; i += 16) {
    __m128i v = _mm_add_epi8(_mm_loadu_si128(reinterpret_cast<const __m128i*>(x + i)), bias);
    v = _mm_add_epi8(v, _mm_slli_si128(v, 1));
    v = _mm_add_epi8(v, _mm_slli_si128(v, 2));
    v = _mm_add_epi8(v, _mm_slli_si128(v, 4));
    v = _mm_add_epi8(v, _mm_slli_si128(v, 8));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(x + i), _mm_add_epi8(v, carry));
    // The block's own total (its byte 15 broadcast) joins the carry: one add on the chain.
    const __m128i last = _mm_srli_si128(v, 15);
    const __m128i two = _mm_unpacklo_epi8(last, last);
    carry = _mm_add_epi8(carry, _mm_shuffle_epi32(_mm_unpacklo_epi16(two, two), 0));
  }
#endif
  for (; i < n; ++i) x[i] = uint8_t(x[i - 1] + x[i] - 128);
}

// out[x] = lo[x] | hi[x] << 8 for x < n: the half values of a ZIP chunk whose bytes OpenEXR
// split into a low half and a high half, rejoined 16 at a time with SSE2.
void join_split_halves(const unsigned char* lo, const unsigned char* hi, size_t n, uint16_t* out) {
  size_t x = 0;
#if defined(__SSE2__)
  for (; x + 16 <= n; x += 16) {
    const __m128i a = _mm_loadu_si128(reinterpret_cast<const __m128i*>(lo + x));
    const __m128i b = _mm_loadu_si128(reinterpret_cast<const __m128i*>(hi + x));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + x), _mm_unpacklo_epi8(a, b));
    _mm_storeu_si128(reinterpret_cast<__m128i*>(out + x + 8), _mm_unpackhi_epi8(a, b));
  }
#endif
  for (; x < n; ++x) out[x] = uint16_t(lo[x] | (hi[x] << 8));
}

#if VLIGHT_X86_SIMD
struct alignas(16) RgbShuffles {
  uint8_t m[3][3][16];  // [output vector][channel][byte]
};

RgbShuffles rgb_shuffles() {
  RgbShuffles t{};
  for (int v = 0; v < 3; ++v)
    for (int c = 0; c < 3; ++c)
      for (int j = 0; j < 8; ++j) {
        const int q = 8 * v + j, pixel = q / 3;
        const bool mine = q % 3 == c;
        t.m[v][c][2 * j] = mine ? uint8_t(2 * pixel) : 0x80;
        t.m[v][c][2 * j + 1] = mine ? uint8_t(2 * pixel + 1) : 0x80;
      }
  return t;
}

// Three planes of halves interleaved, 8 pixels at a time: output vector v (of 3) value j is
// value 8v + j of the row, pixel (8v + j) / 3 of channel (8v + j) % 3; each plane's bytes
// shuffled into place (0x80: zero) and OR-ed. Returns the pixels done.
__attribute__((target("ssse3"))) size_t interleave_rgb_ssse3(const uint16_t* planes, size_t width,
                                                             uint16_t* out) {
  static const RgbShuffles shuffles = rgb_shuffles();
  size_t x = 0;
  for (; x + 8 <= width; x += 8) {
    __m128i in[3];
    for (int c = 0; c < 3; ++c)
      in[c] = _mm_loadu_si128(reinterpret_cast<const __m128i*>(planes + size_t(c) * width + x));
    for (int v = 0; v < 3; ++v) {
      __m128i o = _mm_setzero_si128();
      for (int c = 0; c < 3; ++c) {
        const __m128i m = _mm_load_si128(reinterpret_cast<const __m128i*>(shuffles.m[v][c]));
        o = _mm_or_si128(o, _mm_shuffle_epi8(in[c], m));
      }
      _mm_storeu_si128(reinterpret_cast<__m128i*>(out + 3 * x + 8 * size_t(v)), o);
    }
  }
  return x;
}
#endif

// out[x * n + k] = planes[k * width + x]: n planes of a row's halves, interleaved.
void interleave(const uint16_t* planes, size_t width, size_t n, uint16_t* out) {
  size_t x0 = 0;
#if VLIGHT_X86_SIMD
  if (n == 3 && detail::have_avx2_fma_f16c()) x0 = interleave_rgb_ssse3(planes, width, out);
#endif
  for (size_t k = 0; k < n; ++k)
    for (size_t x = x0; x < width; ++x) out[x * n + k] = planes[k * width + x];
}

#if VLIGHT_X86_SIMD
// interleave_to_float for three planes, 8 pixels at a time: output vector v (of 3) element j
// is value 8v + j of the row, pixel (8v + j) / 3, channel (8v + j) % 3; one permute per plane
// puts each pixel's value in place, blends pick the channel.
__attribute__((target("avx2,f16c"))) size_t rgb_to_float_avx2(const uint16_t* planes, size_t width,
                                                              float* out) {
  const __m256i pixel[3] = {_mm256_setr_epi32(0, 0, 0, 1, 1, 1, 2, 2),
                            _mm256_setr_epi32(2, 3, 3, 3, 4, 4, 4, 5),
                            _mm256_setr_epi32(5, 5, 6, 6, 6, 7, 7, 7)};
  // All ones where the element is channel 1 (g) or 2 (b).
  const __m256 is_g[3] = {_mm256_castsi256_ps(_mm256_setr_epi32(0, -1, 0, 0, -1, 0, 0, -1)),
                          _mm256_castsi256_ps(_mm256_setr_epi32(0, 0, -1, 0, 0, -1, 0, 0)),
                          _mm256_castsi256_ps(_mm256_setr_epi32(-1, 0, 0, -1, 0, 0, -1, 0))};
  const __m256 is_b[3] = {_mm256_castsi256_ps(_mm256_setr_epi32(0, 0, -1, 0, 0, -1, 0, 0)),
                          _mm256_castsi256_ps(_mm256_setr_epi32(-1, 0, 0, -1, 0, 0, -1, 0)),
                          _mm256_castsi256_ps(_mm256_setr_epi32(0, -1, 0, 0, -1, 0, 0, -1))};
  const uint16_t *rs = planes, *gs = planes + width, *bs = planes + 2 * width;
  size_t x = 0;
  for (; x + 8 <= width; x += 8) {
    const __m256 r = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(rs + x)));
    const __m256 g = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(gs + x)));
    const __m256 b = _mm256_cvtph_ps(_mm_loadu_si128(reinterpret_cast<const __m128i*>(bs + x)));
    for (int v = 0; v < 3; ++v) {
      __m256 o = _mm256_permutevar8x32_ps(r, pixel[v]);
      o = _mm256_blendv_ps(o, _mm256_permutevar8x32_ps(g, pixel[v]), is_g[v]);
      o = _mm256_blendv_ps(o, _mm256_permutevar8x32_ps(b, pixel[v]), is_b[v]);
      _mm256_storeu_ps(out + 3 * x + 8 * size_t(v), o);
    }
  }
  return x;
}
#endif

// out[x * n + k] = float(planes[k * width + x]); `row` holds width floats of scratch.
void interleave_to_float(const uint16_t* planes, size_t width, size_t n, float* row, float* out) {
  size_t x0 = 0;
#if VLIGHT_X86_SIMD
  if (n == 3 && detail::have_avx2_fma_f16c()) x0 = rgb_to_float_avx2(planes, width, out);
#endif
  if (x0 == width) return;
  if (n == 1) return half_to_float(planes + x0, width - x0, out + x0);
  for (size_t k = 0; k < n; ++k) {
    half_to_float(planes + k * width + x0, width - x0, row);
    for (size_t x = x0; x < width; ++x) out[x * n + k] = row[x - x0];
  }
}

// One decompressor per thread, freed with it.
libdeflate_decompressor* decompressor() {
  struct Holder {
    libdeflate_decompressor* d = libdeflate_alloc_decompressor();
    ~Holder() { libdeflate_free_decompressor(d); }
  };
  thread_local Holder h;
  return h.d;
}

bool fast_decode(const void* data, size_t size, const ExrHeader& header,
                 const std::vector<std::string>& names, ExrType type, void* out) {
  Reader r{static_cast<const unsigned char*>(data), size};
  if (!has_exr_magic(data, size)) return false;
  r.at = 4;
  const uint32_t version = r.get<uint32_t>();
  if ((version & 0xff) != 2 || (version & ~0x4ffu) != 0) return false;  // tiled, deep, multi-part
  std::vector<FastChannel> channels;
  int compression = -1, line_order = 0;
  int32_t box[4] = {0, 0, -1, -1};
  while (r.ok) {
    const std::string attribute = r.name();
    if (attribute.empty()) break;
    const std::string kind = r.name();
    const int32_t bytes = r.get<int32_t>();
    if (!r.ok || bytes < 0 || size_t(bytes) > r.size - r.at) return false;
    const size_t end = r.at + size_t(bytes);
    if (attribute == "channels" && kind == "chlist") {
      while (r.ok && r.at < end && r.p[r.at] != 0) {
        FastChannel c;
        c.name = r.name();
        c.type = r.get<int32_t>();
        r.get<int32_t>();  // pLinear and reserved
        const int32_t xs = r.get<int32_t>(), ys = r.get<int32_t>();
        if (xs != 1 || ys != 1) return false;
        channels.push_back(c);
      }
    } else if (attribute == "compression" && kind == "compression" && bytes == 1) {
      compression = r.p[r.at];
    } else if (attribute == "dataWindow" && kind == "box2i" && bytes == 16) {
      std::memcpy(box, r.p + r.at, 16);
    } else if (attribute == "lineOrder" && kind == "lineOrder" && bytes == 1) {
      line_order = r.p[r.at];
    } else if (attribute == "tiles") {
      return false;
    }
    r.at = end;
  }
  if (!r.ok || channels.empty() || line_order != 0) return false;
  const int64_t width = int64_t(box[2]) - box[0] + 1, height = int64_t(box[3]) - box[1] + 1;
  if (width != header.width || height != header.height) return false;
  int lines;  // per chunk
  if (compression == 0 || compression == 2)
    lines = 1;
  else if (compression == 3)
    lines = 16;
  else
    return false;
  // Where each file channel goes in the output (-1: not wanted), and the row's layout.
  std::vector<int> to_out(channels.size(), -1);
  size_t row_bytes = 0;
  for (size_t c = 0; c < channels.size(); ++c) {
    const int bpp = channels[c].type == 1 ? 2 : 4;
    row_bytes += size_t(width) * size_t(bpp);
    for (size_t k = 0; k < names.size(); ++k)
      if (names[k] == channels[c].name) to_out[c] = int(k);
    if (to_out[c] >= 0 && channels[c].type != 1) return false;
  }
  for (size_t k = 0; k < names.size(); ++k)
    if (std::find(to_out.begin(), to_out.end(), int(k)) == to_out.end()) return false;
  const int64_t chunks = (height + lines - 1) / lines;
  if (size - r.at < size_t(chunks) * 8) return false;
  const unsigned char* table = r.p + r.at;
  const size_t n = names.size();
  std::vector<unsigned char> packed;
  std::vector<uint16_t> planes(size_t(width) * n);
  std::vector<float> row_floats(static_cast<size_t>(width));
  for (int64_t k = 0; k < chunks; ++k) {
    uint64_t offset;
    std::memcpy(&offset, table + k * 8, 8);
    if (offset > size || size - offset < 8) return false;
    int32_t y, bytes;
    std::memcpy(&y, r.p + offset, 4);
    std::memcpy(&bytes, r.p + offset + 4, 4);
    const int64_t row0 = int64_t(y) - box[1];
    if (row0 != k * lines || bytes < 0 || size_t(bytes) > size - offset - 8) return false;
    const int64_t rows = std::min<int64_t>(lines, height - row0);
    const size_t expected = size_t(rows) * row_bytes;
    const unsigned char* src = r.p + offset + 8;
    const unsigned char* chunk = src;
    if (size_t(bytes) != expected) {  // compressed (a chunk that would not shrink is raw)
      if (compression == 0) return false;
      packed.resize(expected);
      size_t got = 0;
      if (libdeflate_zlib_decompress(decompressor(), src, size_t(bytes), packed.data(), expected,
                                     &got) != LIBDEFLATE_SUCCESS ||
          got != expected)
        return false;
      // OpenEXR's predictor (each byte a difference from the one before, + 128), undone. The
      // bytes were also split, even ones in the first half and odd in the second: the half
      // value at byte 2m is packed[m] | packed[half + m] << 8, read so below.
      undo_predictor(packed.data(), expected);
      chunk = packed.data();
    }
    const size_t half = (expected + 1) / 2;
    const bool split = chunk == packed.data();
    // Per row, each wanted channel's values (the file's name order) gathered into its plane of
    // halves (output order), then the planes interleaved into the output, as halves or as floats.
    for (int64_t yy = 0; yy < rows; ++yy) {
      const unsigned char* line = chunk + size_t(yy) * row_bytes;
      for (size_t c = 0; c < channels.size(); ++c) {
        const int bpp = channels[c].type == 1 ? 2 : 4;
        if (to_out[c] >= 0) {
          uint16_t* values = planes.data() + size_t(to_out[c]) * size_t(width);
          if (split) {  // byte offset 2m of the chunk is packed[m] | packed[half + m] << 8
            const size_t m0 = size_t(line - chunk) / 2;
            join_split_halves(chunk + m0, chunk + half + m0, size_t(width), values);
          } else {
            std::memcpy(values, line, size_t(width) * 2);
          }
        }
        line += size_t(width) * size_t(bpp);
      }
      const size_t at = size_t(row0 + yy) * size_t(width) * n;
      if (type == ExrType::kHalf)
        interleave(planes.data(), size_t(width), n, static_cast<uint16_t*>(out) + at);
      else
        interleave_to_float(planes.data(), size_t(width), n, row_floats.data(),
                            static_cast<float*>(out) + at);
    }
  }
  return true;
}

// The size an attribute value of a fixed-size OpenEXR type has (0: not one of those).
size_t fixed_attribute_size(const std::string& kind) {
  static const std::map<std::string, size_t> sizes = {
      {"box2i", 16},   {"box2f", 16},    {"compression", 1}, {"chromaticities", 32},
      {"double", 8},   {"envmap", 1},    {"float", 4},       {"int", 4},
      {"keycode", 28}, {"lineOrder", 1}, {"m33f", 36},       {"m33d", 72},
      {"m44f", 64},    {"m44d", 128},    {"rational", 8},    {"tiledesc", 9},
      {"timecode", 8}, {"v2i", 8},       {"v2f", 8},         {"v2d", 16},
      {"v3i", 12},     {"v3f", 12},      {"v3d", 24},        {"deepImageState", 1}};
  const auto it = sizes.find(kind);
  return it == sizes.end() ? 0 : it->second;
}

// "" when an attribute value of type `kind` is laid out as its `bytes` say. OpenEXR reads the
// fixed-size types, a channel list (up to its empty name), a preview (its width x height) and
// a string vector (each string's length) by their own content, not by the attribute's size,
// and allocates what that content claims: where the two disagree it would read the next
// attribute from elsewhere, or allocate gigabytes for a small file.
std::string attribute_layout(const unsigned char* v, size_t bytes, const std::string& kind) {
  if (const size_t fixed = fixed_attribute_size(kind); fixed && bytes != fixed)
    return "a " + kind + " has " + std::to_string(fixed);
  if (kind == "chlist") {
    Reader c{v, bytes};
    while (true) {
      const std::string name = c.name();
      if (!c.ok) return "the channel list runs past its size";
      if (name.empty()) break;
      if (bytes - c.at < 16) return "the channel list runs past its size";
      c.at += 16;  // pixel type, pLinear and reserved, x and y sampling
    }
    if (c.at != bytes) return "the channel list ends before its size";
  } else if (kind == "preview") {
    uint32_t w = 0, h = 0;
    if (bytes >= 8) std::memcpy(&w, v, 4), std::memcpy(&h, v + 4, 4);
    if (bytes < 8 || uint64_t(w) * h * 4 + 8 != bytes) return "the preview is not its size";
  } else if (kind == "stringvector") {
    size_t at = 0;
    while (at < bytes) {
      int32_t len = -1;
      if (bytes - at >= 4) std::memcpy(&len, v + at, 4);
      if (len < 0 || size_t(len) > bytes - at - 4) return "a string runs past the vector's size";
      at += 4 + size_t(len);
    }
  }
  return "";
}

// Before OpenEXR sees a header (the first `size` bytes of a file of `total`): every attribute
// within the file, its data window (and tiles) within vlight's limits, since OpenEXR allocates
// what they claim before it reads (a 1 KB file claiming a 2 GB string or 2^30 rows). "" when
// fine or when the header runs past the bytes given (OpenEXR then reads it).
std::string preflight(const void* data, size_t size, size_t total) {
  Reader r{static_cast<const unsigned char*>(data), size};
  if (!has_exr_magic(data, size)) return "";
  r.at = 8;
  int64_t w = -1, h = -1;
  uint32_t tile_x = 0, tile_y = 0;
  while (r.ok) {
    const std::string attribute = r.name();
    if (!r.ok || attribute.empty()) break;
    const std::string kind = r.name();
    const int32_t bytes = r.get<int32_t>();
    if (!r.ok) return "";
    if (bytes < 0 || size_t(bytes) > total - r.at)
      return "header attribute " + attribute + " claims " + std::to_string(bytes) +
             " bytes, more than the file holds";
    if (size_t(bytes) > r.size - r.at) return "";
    if (std::string e = attribute_layout(r.p + r.at, size_t(bytes), kind); !e.empty())
      return "header attribute " + attribute + " (" + kind + ", " + std::to_string(bytes) +
             " bytes): " + e;
    if (attribute == "dataWindow" && kind == "box2i" && bytes == 16) {
      int32_t box[4];
      std::memcpy(box, r.p + r.at, 16);
      w = int64_t(box[2]) - box[0] + 1, h = int64_t(box[3]) - box[1] + 1;
    } else if (attribute == "tiles" && kind == "tiledesc" && bytes >= 8) {
      std::memcpy(&tile_x, r.p + r.at, 4);
      std::memcpy(&tile_y, r.p + r.at + 4, 4);
    }
    r.at += size_t(bytes);
  }
  if (w == -1 && h == -1) return "";
  if (w <= 0 || h <= 0 || w > kMaxImageDimension || h > kMaxImageDimension)
    return "declared size " + std::to_string(w) + "x" + std::to_string(h) + " is out of range";
  if ((tile_x || tile_y) && (tile_x == 0 || tile_y == 0 ||
                             ((w + tile_x - 1) / tile_x) * ((h + tile_y - 1) / tile_y) > (1 << 22)))
    return "declared tiles " + std::to_string(tile_x) + "x" + std::to_string(tile_y) +
           " are out of range";
  return "";
}

}  // namespace

bool has_exr_magic(const void* data, size_t size) {
  return size >= 4 && std::memcmp(data, "\x76\x2f\x31\x01", 4) == 0;
}

bool is_exr_file(const fs::path& file) {
  char magic[4] = {};
  std::ifstream in(file, std::ios::binary);
  in.read(magic, 4);
  return in && has_exr_magic(magic, 4);
}

Expected<ExrHeader> decode_exr_header(const std::string& name, const void* data, size_t size) {
  if (std::string e = preflight(data, size, size); !e.empty()) return make_error(name, "", e);
  try {
    MemoryIStream stream(name, data, size);
    Imf::InputFile in(stream);
    ExrHeader h = header_of(in.header());
    if (Status s = check_size(name, h); !s) return s.error();
    return h;
  } catch (const std::exception& e) {
    return make_error(name, "", "cannot be read: " + first_line(e));
  }
}

Expected<ExrHeader> read_exr_header(const fs::path& file) {
  std::error_code ec;
  if (!fs::is_regular_file(file, ec)) return make_error(file.string(), "", "no such file");
  {  // the first 256 KB, for the preflight (a header longer than that goes to OpenEXR as is)
    std::vector<char> head(size_t(256) << 10);
    std::ifstream in(file, std::ios::binary);
    in.read(head.data(), std::streamsize(head.size()));
    const uint64_t total = fs::file_size(file, ec);
    if (std::string e =
            preflight(head.data(), size_t(in.gcount()), ec ? size_t(in.gcount()) : total);
        !e.empty())
      return make_error(file.string(), "", e);
  }
  try {
    Imf::InputFile in(file.c_str());
    ExrHeader h = header_of(in.header());
    if (Status s = check_size(file.string(), h); !s) return s.error();
    return h;
  } catch (const std::exception& e) {
    return make_error(file.string(), "", "cannot be read: " + first_line(e));
  }
}

Status decode_exr_pixels(const std::string& name, const void* data, size_t size,
                         const ExrHeader& header, const std::vector<std::string>& names,
                         ExrType type, void* out) {
  for (const std::string& n : names)
    if (std::find(header.channels.begin(), header.channels.end(), n) == header.channels.end())
      return make_error(name, "", "has no channel " + n);
  try {
    if (fast_decode(data, size, header, names, type, out)) return {};
  } catch (const std::exception&) {  // out of memory: OpenEXR's path says so, or manages
  }
  try {
    MemoryIStream stream(name, data, size);
    Imf::InputFile in(stream);
    const Imath::Box2i dw = in.header().dataWindow();
    if (dw.max.x - dw.min.x + 1 != header.width || dw.max.y - dw.min.y + 1 != header.height)
      return make_error(name, "", "changed while it was read");
    const size_t element = type == ExrType::kHalf ? 2 : 4, n = names.size();
    const size_t xs = element * n, ys = xs * size_t(header.width);
    // Slices address pixel (x, y) of the data window at base + x xs + y ys.
    char* base =
        static_cast<char*>(out) - int64_t(dw.min.x) * int64_t(xs) - int64_t(dw.min.y) * int64_t(ys);
    Imf::FrameBuffer fb;
    for (size_t c = 0; c < n; ++c)
      fb.insert(names[c], Imf::Slice(type == ExrType::kHalf ? Imf::HALF : Imf::FLOAT,
                                     base + c * element, xs, ys));
    in.setFrameBuffer(fb);
    in.readPixels(dw.min.y, dw.max.y);
    return {};
  } catch (const std::exception& e) {
    return make_error(name, "", "cannot be decoded: " + first_line(e));
  }
}

Status write_exr_channels(const fs::path& file, int width, int height,
                          const std::vector<std::string>& names, ExrType data_type,
                          const void* data, ExrType file_type,
                          const std::map<std::string, std::string>& strings, bool sync) {
  if (width <= 0 || height <= 0 || names.empty())
    return make_error(file.string(), "", "empty image");
  // OpenEXR converts pixel types when reading, not when writing: the data in the file's type.
  const size_t values = size_t(width) * height * names.size();
  std::vector<uint16_t> halves;
  std::vector<float> floats;
  if (data_type != file_type) {
    if (file_type == ExrType::kHalf) {
      halves.resize(values);
      const float* f = static_cast<const float*>(data);
      for (size_t i = 0; i < values; ++i) halves[i] = Imath::half(f[i]).bits();
      data = halves.data();
    } else {
      floats.resize(values);
      const uint16_t* h = static_cast<const uint16_t*>(data);
      for (size_t i = 0; i < values; ++i) {
        Imath::half v;
        v.setBits(h[i]);
        floats[i] = float(v);
      }
      data = floats.data();
    }
    data_type = file_type;
  }
  try {
    Imf::Header header(width, height);
    header.compression() = Imf::ZIP_COMPRESSION;
    for (const std::string& n : names)
      header.channels().insert(n,
                               Imf::Channel(file_type == ExrType::kHalf ? Imf::HALF : Imf::FLOAT));
    for (const auto& [key, value] : strings) header.insert(key, Imf::StringAttribute(value));
    MemoryOStream stream(file.string());
    {
      Imf::OutputFile out(stream, header);
      const size_t element = data_type == ExrType::kHalf ? 2 : 4, n = names.size();
      const size_t xs = element * n, ys = xs * size_t(width);
      Imf::FrameBuffer fb;
      for (size_t c = 0; c < n; ++c)
        fb.insert(
            names[c],
            Imf::Slice(data_type == ExrType::kHalf ? Imf::HALF : Imf::FLOAT,
                       const_cast<char*>(static_cast<const char*>(data)) + c * element, xs, ys));
      out.setFrameBuffer(fb);
      out.writePixels(height);
    }  // the destructor writes the offset table
    return write_bytes_atomic(file, stream.bytes().data(), stream.bytes().size(), sync);
  } catch (const std::exception& e) {
    return make_error(file.string(), "", "cannot be encoded: " + first_line(e));
  }
}

ImageHeader to_image_header(const ExrHeader& h) {
  ImageHeader out;
  out.width = h.width;
  out.height = h.height;
  out.channels = int(h.channels.size());
  out.format = "openexr";
  out.exposure_time_s = h.exposure_time_s;
  out.f_number = h.f_number;
  out.iso = h.iso;
  return out;
}

std::vector<std::string> default_channel_names(int channels) {
  if (channels == 1) return {"Y"};
  std::vector<std::string> names;
  static const char* const first[] = {"R", "G", "B", "A"};
  for (int c = 0; c < channels; ++c)
    names.push_back(c < 4 ? first[c] : "channel" + std::to_string(c));
  return names;
}

}  // namespace vlight::lightfield
