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

#include <algorithm>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <tuple>

#include "vlight/lightfield/file_io.h"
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

std::vector<std::string> default_channel_names(int channels) {
  if (channels == 1) return {"Y"};
  std::vector<std::string> names;
  static const char* const first[] = {"R", "G", "B", "A"};
  for (int c = 0; c < channels; ++c)
    names.push_back(c < 4 ? first[c] : "channel" + std::to_string(c));
  return names;
}

}  // namespace vlight::lightfield
