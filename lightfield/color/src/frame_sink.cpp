#include "vlight/lightfield/frame_sink.h"

#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/limits.h"
#include "vlight/lightfield/progress.h"

namespace vlight::lightfield {
namespace fs = std::filesystem;

bool has_extension(const fs::path& file, const char* lower) {
  std::string ext = file.extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == lower;
}

namespace {
bool image_ext(const fs::path& f) { return has_extension(f, ".png") || has_extension(f, ".exr"); }
}  // namespace

FrameSink::FrameSink(std::string option, fs::path output, std::string format)
    : option_(std::move(option)), output_(std::move(output)), format_(std::move(format)) {}

FrameSink::~FrameSink() {
  std::error_code ec;
  if (!staging_.empty()) fs::remove_all(staging_, ec);
}

Status FrameSink::check(int frames, bool layers) {
  several_ = frames != 1;
  const std::string out = output_.string();
  if (!several_) {
    if (!image_ext(output_))
      return Error{option_ + ": '" + out + "' must end in .png or .exr (one frame)"};
    if (layers && !has_extension(output_, ".exr"))
      return Error{"--layers: the output must be an OpenEXR file (.exr)"};
    return {};
  }
  const std::string count = frames > 0 ? std::to_string(frames) + " frames" : "several frames";
  if (layers) return Error{"--layers writes one frame; this run has " + count};
  if (image_ext(output_))
    return Error{option_ + ": " + count + " go into a directory, but '" + out +
                 "' names an image file"};
  return {};
}

fs::path FrameSink::dir() const {
  fs::path d = output_.lexically_normal();
  if (d.filename().empty()) d = d.parent_path();
  return d;
}

Status FrameSink::open() {
  if (!several_) return {};
  const fs::path d = dir();
  std::error_code ec;
  if (fs::exists(d, ec) && !fs::is_directory(d, ec))
    return Error{output_.string() + ": exists and is not a directory"};
  std::string name = ".";  // built piecewise: GCC 12 misreports "." + string (-Wrestrict)
  name += d.filename().string();
  name += kTemporaryMarker + std::to_string(::getpid());
  staging_ = (d.has_parent_path() ? d.parent_path() : fs::path(".")) / name;
  remove_dead_temporaries(staging_.parent_path());  // a killed run's frames
  fs::remove_all(staging_, ec);
  fs::create_directories(staging_, ec);
  if (ec) return Error{staging_.string() + ": cannot be created: " + ec.message()};
  staging_hold_ = TemporaryHold(staging_);
  return {};
}

namespace {
std::string frame_name(int i, const std::string& format) {
  char name[64];
  std::snprintf(name, sizeof(name), "frame_%04d.%s", i, format.c_str());
  return name;
}
}  // namespace

fs::path FrameSink::write_path(int i) const {
  return several_ ? staging_ / frame_name(i, format_) : output_;
}
fs::path FrameSink::final_path(int i) const {
  return several_ ? dir() / frame_name(i, format_) : output_;
}

Expected<const DisplayTransform*> FrameSink::display() {
  if (!display_) {
    auto d = DisplayTransform::create();
    if (!d) return d.error();
    display_.emplace(std::move(*d));
  }
  return &*display_;
}

Status FrameSink::write(int i, const Image& frame) {
  const fs::path file = write_path(i);
  if (has_extension(file, ".exr")) return write_exr(file, frame);
  auto d = display();
  if (!d) return d.error();
  std::vector<uint8_t> bytes;
  (*d)->to_srgb8(frame, &bytes);
  return write_png8(file, frame.width, frame.height, 3, bytes);
}

Status FrameSink::commit() {
  if (!several_) return {};
  const fs::path d = dir();
  std::error_code ec;
  fs::create_directories(d, ec);
  if (ec || !fs::is_directory(d))
    return Error{output_.string() + ": cannot create the output directory" +
                 (ec ? ": " + ec.message() : "")};
  for (const auto& e : fs::directory_iterator(staging_)) {
    fs::rename(e.path(), d / e.path().filename(), ec);
    if (ec)
      return Error{(d / e.path().filename()).string() +
                   ": cannot be moved into place: " + ec.message()};
  }
  return {};
}

Expected<double> write_frame_sequence(FrameSink& sink, int n, int width, int height,
                                      int sheet_width,
                                      const std::function<Status(int, Image*)>& render,
                                      bool progress) {
  if (n < 1 || width < 1 || height < 1) return Error{"no frames to write"};
  if (Status s = sink.open(); !s) return s.error();
  auto display = sink.display();  // the contact sheet's thumbnails are display-referred
  if (!display) return display.error();
  const int shown = std::min(n, kMaxContactSheetFrames);  // evenly spaced
  auto on_sheet = [&](int i) {
    return i == 0 || (int64_t(i) * shown) / n != (int64_t(i - 1) * shown) / n;
  };
  const int columns = std::max(1, int(std::ceil(std::sqrt(shown * 1.5))));
  const int tw = sheet_width > 0 ? sheet_width : std::min(width, std::max(64, 1600 / columns));
  const int th = std::max(1, int(std::lround(double(tw) * height / width)));
  std::vector<Image> thumbs;
  std::vector<double> ms;  // per frame; the first ones include loading images
  Progress bar("render", n, progress);
  Image frame;
  for (int i = 0; i < n; ++i) {
    const auto t0 = std::chrono::steady_clock::now();
    if (Status s = render(i, &frame); !s) return s.error();
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (Status s = sink.write(i, frame); !s) return s.error();
    if (on_sheet(i)) {
      Image thumb = resize(frame, tw, th);
      (*display)->apply(thumb);
      thumbs.push_back(std::move(thumb));
    }
    bar.advance();
  }
  bar.finish();
  const Image sheet = tile_images(thumbs, columns, 4, 0.1f);
  if (Status s = write_png_display(sink.staged("contact_sheet.png"), sheet); !s) return s.error();
  if (Status s = sink.commit(); !s) return s.error();
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

}  // namespace vlight::lightfield
