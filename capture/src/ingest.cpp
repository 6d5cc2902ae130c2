// Ingest of photographs into a package (see ingest.h).
#include "vlight/capture/ingest.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <ctime>
#include <map>
#include <mutex>
#include <set>
#include <sstream>

#include "vlight/capture/plan.h"
#include "vlight/interop/lp.h"
#include "vlight/lightfield/color.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/progress.h"

namespace vlight::capture {
namespace fs = std::filesystem;
using lightfield::Image;

Status IngestOptions::check() const {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return make_error(folder.string(), "", "is not a folder");
  const int sources =
      int(!plan.empty()) + int(!lp.empty()) + int(!csv.empty()) + int(!lights.empty());
  if (sources != 1) return Error{"lights: give exactly one of --plan, --lp, --csv, --calibrate"};
  if (crop && ((*crop)[0] < 0 || (*crop)[1] < 0 || (*crop)[2] < 1 || (*crop)[3] < 1))
    return Error{"crop: X,Y must be >= 0 and W,H >= 1"};
  if (max_size < 0 || max_size > kMaxImageDimension)
    return Error{"max-size: must be in 0.." + std::to_string(kMaxImageDimension)};
  if (max_pixels < 1) return Error{"max-pixels: must be >= 1"};
  // Lights given in code get the checks a light file's rows get.
  if (lights.size() > size_t(kMaxLights))
    return Error{"lights: more than " + std::to_string(kMaxLights)};
  std::set<std::string> files;
  for (size_t i = 0; i < lights.size(); ++i) {
    const std::string where = "lights[" + std::to_string(i) + "]";
    const glm::dvec3& c = lights[i].coord;
    if (!std::isfinite(c.x) || !std::isfinite(c.y) || !std::isfinite(c.z) ||
        std::abs(c.x) > kMaxCoordinateM || std::abs(c.y) > kMaxCoordinateM ||
        std::abs(c.z) > kMaxCoordinateM)
      return Error{where + ": not a finite coordinate within the limit"};
    if (lights_directional && std::abs(glm::length(c) - 1) > 1e-6)
      return Error{where + ": not a unit direction"};
    if (lights[i].file.empty() || !files.insert(lights[i].file).second)
      return Error{where + ": file '" + lights[i].file + "' empty or given twice"};
  }
  return {};
}

namespace {

struct Source {
  std::string name;  // as the light file names it
  fs::path path;
  glm::dvec3 coord;  // rig frame: a position (planar) or a unit direction (directional)
};

fs::path resolve(const fs::path& folder, const std::string& name) {
  fs::path p(name);
  return p.is_absolute() ? p : folder / p;
}

Expected<std::vector<Source>> csv_sources(const IngestOptions& o) {
  auto text = lightfield::read_text_file(o.csv, int64_t(64) << 20);
  if (!text) return text.error();
  std::vector<Source> out;
  std::istringstream in(*text);
  std::string line;
  int n = 0;
  while (std::getline(in, line)) {
    ++n;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos || line[0] == '#') continue;
    std::vector<std::string> f;
    std::stringstream ls(line);
    for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
    const std::string where = o.csv.string() + ":" + std::to_string(n);
    glm::dvec3 p;
    bool numbers = f.size() == 4;
    for (int k = 0; k < 3 && numbers; ++k) {
      char* end = nullptr;
      p[k] = std::strtod(f[1 + k].c_str(), &end);
      numbers = end != f[1 + k].c_str() && *end == '\0' && std::isfinite(p[k]) &&
                std::abs(p[k]) <= kMaxCoordinateM;
    }
    if (!numbers) {
      if (out.empty() && n == 1) continue;  // a header row
      return Error{where + ": expected file,x,y,z with finite coordinates"};
    }
    out.push_back({f[0], resolve(o.folder, f[0]), p});
    if (out.size() > size_t(kMaxLights)) return Error{o.csv.string() + ": too many rows"};
  }
  if (out.empty()) return Error{o.csv.string() + ": no rows"};
  return out;
}

Expected<std::vector<Source>> list_sources(const IngestOptions& o, bool* directional,
                                           std::vector<std::string>* warnings) {
  *directional = false;
  if (!o.lights.empty()) {
    *directional = o.lights_directional;
    std::vector<Source> out;
    for (const auto& l : o.lights) out.push_back({l.file, resolve(o.folder, l.file), l.coord});
    return out;
  }
  if (!o.lp.empty()) {
    auto lp = interop::read_lp(o.lp, /*check_files=*/false);
    if (!lp) return lp.error();
    *warnings = lp->warnings;
    *directional = true;
    std::vector<Source> out;
    for (const auto& e : lp->entries)
      out.push_back({e.file, resolve(o.folder, e.file), interop::rti_to_rig(e.direction)});
    return out;
  }
  if (!o.csv.empty()) return csv_sources(o);
  auto plan = read_plan(o.plan);
  if (!plan) return plan.error();
  std::vector<fs::path> files;
  std::error_code ec;
  for (const auto& e : fs::directory_iterator(o.folder, ec))
    if (e.is_regular_file() && is_image_file(e.path())) files.push_back(e.path());
  std::sort(files.begin(), files.end());
  if (files.size() != plan->size())
    return Error{o.folder.string() + ": " + std::to_string(files.size()) + " photographs, but " +
                 o.plan.string() + " has " + std::to_string(plan->size()) + " lights"};
  *directional = plan->directional();  // a dome plan: distant lights
  const std::vector<glm::dvec3>& coords = *directional ? plan->directions : plan->positions;
  std::vector<Source> out;
  for (size_t i = 0; i < files.size(); ++i)
    out.push_back({files[i].filename().string(), files[i], coords[i]});
  return out;
}

// RGB from 1, 3 or 4 channels.
Image to_rgb(const Image& in) {
  if (in.channels == 3) return in;
  Image out(in.width, in.height, 3);
  for (size_t p = 0; p < size_t(in.width) * in.height; ++p)
    for (int c = 0; c < 3; ++c)
      out.pixels[3 * p + c] = in.pixels[p * in.channels + (in.channels == 1 ? 0 : c)];
  return out;
}

Image crop_image(const Image& in, const std::array<int, 4>& r) {
  Image out(r[2], r[3], in.channels);
  for (int y = 0; y < r[3]; ++y)
    std::copy(in.row(r[1] + y) + size_t(r[0]) * in.channels,
              in.row(r[1] + y) + size_t(r[0] + r[2]) * in.channels, out.row(y));
  return out;
}

double exposure_of(const lightfield::ImageHeader& h) {
  if (h.exposure_time_s > 0 && h.f_number > 0 && h.iso > 0)
    return h.exposure_time_s * h.iso / (h.f_number * h.f_number);
  return 0.0;
}

std::string utc_now() {
  std::time_t now = std::time(nullptr);
  std::tm tm{};
  gmtime_r(&now, &tm);
  char buf[32];
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

// What makes a converted image reusable: the source file's identity and every option that
// changes the conversion.
std::string source_key(const fs::path& p, const std::string& signature) {
  std::error_code ec;
  auto size = fs::file_size(p, ec);
  auto mtime = fs::last_write_time(p, ec).time_since_epoch().count();
  return p.string() + "|" + std::to_string(size) + "|" + std::to_string(mtime) + "|" + signature;
}

}  // namespace

bool is_image_file(const fs::path& p) {
  static const char* kExt[] = {".jpg", ".jpeg", ".png", ".tif", ".tiff", ".exr", ".hdr", ".bmp",
                               ".tga", ".webp", ".ppm", ".pgm", ".dpx",  ".jp2", ".cr2", ".cr3",
                               ".nef", ".arw",  ".dng", ".raf", ".orf",  ".rw2", ".pef", ".srw"};
  std::string e = p.extension().string();
  std::transform(e.begin(), e.end(), e.begin(), ::tolower);
  return std::find(std::begin(kExt), std::end(kExt), e) != std::end(kExt);
}

Expected<IngestReport> ingest(const IngestOptions& o, const fs::path& destination) {
  if (Status s = o.check(); !s) return s.error();
  IngestReport report;
  bool directional = false;
  auto sources = list_sources(o, &directional, &report.warnings);
  if (!sources) return sources.error();
  auto color = lightfield::ColorToLinear::create(o.colorspace, o.ocio_config);
  if (!color) return color.error();

  // 1. Every photograph's header, before anything is decoded.
  const int n = int(sources->size());
  std::vector<lightfield::ImageHeader> headers(n);
  std::vector<std::string> bad(n);
  int ref = -1;
  for (int i = 0; i < n; ++i) {
    const Source& s = (*sources)[i];
    auto h = lightfield::read_image_header(s.path);
    if (!h) {
      std::string m = h.message();
      if (m.rfind(s.path.string(), 0) == 0) m = m.substr(s.path.string().size() + 2);
      bad[i] = s.name + ": " + m;
      continue;
    }
    headers[i] = *h;
    if (int64_t(h->width) * h->height > o.max_pixels) {
      bad[i] = s.name + ": declared size " + std::to_string(h->width) + "x" +
               std::to_string(h->height) + " exceeds the limit of " + std::to_string(o.max_pixels) +
               " pixels";
    } else if (h->channels != 1 && h->channels != 3 && h->channels != 4) {
      bad[i] = s.name + ": " + std::to_string(h->channels) + " channels (1, 3 or 4 supported)";
    } else if (ref < 0) {
      ref = i;
    } else if (h->width != headers[ref].width || h->height != headers[ref].height ||
               h->channels != headers[ref].channels) {
      bad[i] = s.name + ": " + std::to_string(h->width) + "x" + std::to_string(h->height) + "x" +
               std::to_string(h->channels) + ", but " + (*sources)[ref].name + " is " +
               std::to_string(headers[ref].width) + "x" + std::to_string(headers[ref].height) +
               "x" + std::to_string(headers[ref].channels);
    }
  }
  auto bad_summary = [&](const std::vector<std::string>& b) {
    std::string m;
    int count = 0;
    for (const auto& x : b)
      if (!x.empty()) m += (count++ ? "; " : "") + x;
    return std::pair{count, m};
  };
  if (auto [count, m] = bad_summary(bad); count > 0 && !o.skip_bad)
    return Error{o.folder.string() + ": " + std::to_string(count) + " bad photograph" +
                 (count > 1 ? "s" : "") + " (--skip-bad leaves them out): " + m};
  if (ref < 0) return Error{o.folder.string() + ": no usable photographs"};

  // 2. The output size.
  const int in_w = headers[ref].width, in_h = headers[ref].height;
  std::array<int, 4> crop = o.crop.value_or(std::array<int, 4>{0, 0, in_w, in_h});
  if (int64_t(crop[0]) + crop[2] > in_w || int64_t(crop[1]) + crop[3] > in_h)  // no overflow
    return Error{"crop: " + std::to_string(crop[0]) + "," + std::to_string(crop[1]) + "," +
                 std::to_string(crop[2]) + "," + std::to_string(crop[3]) + " leaves the " +
                 std::to_string(in_w) + "x" + std::to_string(in_h) + " photographs"};
  int out_w = crop[2], out_h = crop[3];
  if (o.max_size > 0 && std::max(out_w, out_h) > o.max_size) {
    const double s = double(o.max_size) / std::max(out_w, out_h);
    out_w = std::max(1, int(std::lround(out_w * s)));
    out_h = std::max(1, int(std::lround(out_h * s)));
  }
  const double ref_exposure = exposure_of(headers[ref]);
  if (o.normalize_exposure && ref_exposure <= 0)
    report.warnings.push_back((*sources)[ref].name +
                              ": no EXIF exposure (time, f-number, ISO); exposures not normalised");

  // One photograph -> scene-linear RGB at the output size (ambient subtracted, exposure scaled).
  auto convert = [&](const fs::path& path, const lightfield::ImageHeader& h,
                     const Image* ambient) -> Expected<Image> {
    auto img = lightfield::read_image(path, o.max_pixels);
    if (!img) return img.error();
    if (img->width != in_w || img->height != in_h)
      return make_error(path.string(), "", "decoded size differs from its header");
    Image rgb = to_rgb(*img);
    if (o.crop) rgb = crop_image(rgb, crop);
    color->apply(rgb);
    if (o.normalize_exposure && ref_exposure > 0) {
      const double e = exposure_of(h);
      const float scale = e > 0 ? float(ref_exposure / e) : 1.0f;
      for (float& v : rgb.pixels) v *= scale;
    }
    if (ambient)
      for (size_t j = 0; j < rgb.pixels.size(); ++j)
        rgb.pixels[j] = std::max(0.0f, rgb.pixels[j] - ambient->pixels[j]);
    if (out_w != rgb.width || out_h != rgb.height) rgb = lightfield::resize(rgb, out_w, out_h);
    for (float& v : rgb.pixels) v = std::isfinite(v) ? std::max(v, 0.0f) : 0.0f;
    return rgb;
  };

  // 3. The ambient photograph (at the photographs' own size, for the subtraction).
  std::optional<Image> ambient_full;
  if (!o.ambient.empty()) {
    auto h = lightfield::read_image_header(o.ambient);
    if (!h) return h.error();
    if (h->width != in_w || h->height != in_h)
      return make_error(o.ambient.string(), "",
                        "is " + std::to_string(h->width) + "x" + std::to_string(h->height) +
                            ", the photographs " + std::to_string(in_w) + "x" +
                            std::to_string(in_h));
    auto a = lightfield::read_image(o.ambient, o.max_pixels);
    if (!a) return a.error();
    Image rgb = to_rgb(*a);
    if (o.crop) rgb = crop_image(rgb, crop);
    color->apply(rgb);
    if (o.normalize_exposure && ref_exposure > 0 && exposure_of(*h) > 0) {
      const float scale = float(ref_exposure / exposure_of(*h));
      for (float& v : rgb.pixels) v *= scale;
    }
    ambient_full = std::move(rgb);
  }

  // 4. The work directory: converted images survive an interrupted run.
  fs::path dest = fs::absolute(destination);
  if (dest.filename().empty()) dest = dest.parent_path();
  const fs::path work = dest.parent_path() / ("." + dest.filename().string() + ".ingest");
  // One writer at a time for this destination (its staging folder included).
  auto dest_lock = lightfield::DestinationLock::acquire(dest);
  if (!dest_lock) return dest_lock.error();
  // Refused now rather than after every photograph is converted.
  if (Status s = lightfield::check_package_destination(destination); !s) return s.error();
  std::error_code ec;
  const bool work_existed = fs::exists(work, ec);
  fs::create_directories(work, ec);
  if (ec) return make_error(work.string(), "", "cannot be created: " + ec.message());
  std::string created;
  if (auto t = lightfield::read_text_file(work / "created", 64))
    created = *t;
  else {
    created = utc_now();
    if (Status s = lightfield::write_file_atomic(work / "created", created); !s) {
      if (!work_existed) fs::remove_all(work, ec);
      return s.error();
    }
  }
  std::ostringstream sig;
  sig << o.colorspace << "|" << o.ocio_config.string() << "|" << o.ambient.string() << "|"
      << (o.ambient.empty() ? std::string() : source_key(o.ambient, "")) << "|"
      << o.normalize_exposure << "|" << crop[0] << "," << crop[1] << "," << crop[2] << ","
      << crop[3] << "|" << out_w << "x" << out_h;
  const std::string signature = sig.str();

  // 5. Decode and convert in parallel.
  std::vector<fs::path> converted(n);
  std::atomic<int> reused{0}, done{0};
  std::atomic<bool> interrupted{false};
  std::mutex mutex;
  vlight::Progress progress("ingest", n, o.progress);
  tbb::parallel_for(0, n, [&](int i) {
    if (interrupted || !bad[i].empty()) return;
    const Source& s = (*sources)[i];
    char name[32];
    std::snprintf(name, sizeof(name), "%05d", i);
    const fs::path exr = work / (std::string(name) + ".exr"),
                   key_file = work / (std::string(name) + ".key");
    const std::string key = source_key(s.path, signature);
    // The key file: the source's key, then the staged EXR's SHA-256, so that a staged file
    // truncated, replaced or swapped since is converted again rather than reused.
    auto old_key = lightfield::read_text_file(key_file, 1 << 16);
    bool reuse = false;
    if (old_key && old_key->rfind(key + "\n", 0) == 0) {
      auto staged = lightfield::sha256_file(exr);
      reuse = staged && old_key->substr(key.size() + 1) == *staged;
    }
    if (reuse) {
      converted[i] = exr;
      ++reused;
    } else {
      auto img = convert(s.path, headers[i], ambient_full ? &*ambient_full : nullptr);
      Status st = img ? lightfield::write_exr(exr, *img, lightfield::ExrPixelType::kHalf, true)
                      : Status(img.error());
      if (st) {
        auto staged = lightfield::sha256_file(exr);
        st = staged ? lightfield::write_file_atomic(key_file, key + "\n" + *staged)
                    : Status(staged.error());
      }
      if (!st) {
        std::lock_guard<std::mutex> lock(mutex);
        std::string m = st.message();
        if (m.rfind(s.path.string(), 0) == 0) m = m.substr(s.path.string().size() + 2);
        bad[i] = s.name + ": " + m;
        return;
      }
      converted[i] = exr;
    }
    progress.advance();
    const int k = ++done;
    if (o.on_image) {
      std::lock_guard<std::mutex> lock(mutex);
      if (!o.on_image(k, n)) interrupted = true;
    }
  });
  progress.finish();
  // A failure from here on keeps the staging folder when it holds converted photographs (the
  // same command, rerun, reuses them; the message says where they are); one that holds none
  // (nothing converted, and no earlier run's) is removed.
  auto failed = [&](const std::string& message) -> Error {
    int staged = done.load();
    if (staged == 0 && work_existed) {  // an earlier run's, if any are left
      std::error_code it;
      for (const auto& e : fs::directory_iterator(work, it))
        if (e.path().extension() == ".key") ++staged;
    }
    if (staged == 0) {
      std::error_code rm;
      fs::remove_all(work, rm);
      return Error{message};
    }
    return Error{message + " (" + std::to_string(staged) + " converted photograph" +
                 (staged == 1 ? "" : "s") + " kept in " + work.string() +
                 " for a rerun; remove it to start over)"};
  };
  if (interrupted)
    return Error{dest.string() + ": interrupted after " + std::to_string(done.load()) + " of " +
                 std::to_string(n) + " photographs; the same command resumes from " +
                 work.string()};
  if (auto [count, m] = bad_summary(bad); count > 0 && !o.skip_bad)
    return failed(o.folder.string() + ": " + std::to_string(count) + " bad photograph" +
                  (count > 1 ? "s" : "") + " (--skip-bad leaves them out): " + m);

  // 6. The package.
  lightfield::Manifest m;
  m.camera = lightfield::Camera::from_fov(out_w, out_h, 30.0);
  if (o.camera) {  // the camera the lights were found with
    if (o.camera->width != out_w || o.camera->height != out_h)
      return failed("camera: " + std::to_string(o.camera->width) + "x" +
                    std::to_string(o.camera->height) + ", the package's images are " +
                    std::to_string(out_w) + "x" + std::to_string(out_h) +
                    " (--crop and --max-size change their size)");
    m.camera = *o.camera;
  }
  if (directional) {
    m.domain.kind = lightfield::DomainKind::kDirectional;
    if (!o.camera) {
      m.domain.object_center = glm::dvec3(0.0);
      m.camera.rig_to_camera[3][2] = 1.0;  // camera 1 m in front of the object, looking at it
    }
  }
  std::vector<int> used;
  double mean_z = 0;
  for (int i = 0; i < n; ++i) {
    if (!bad[i].empty()) {
      report.skipped.push_back(bad[i]);
      continue;
    }
    lightfield::LightSample l;
    if (directional)
      l.direction = (*sources)[i].coord;
    else
      l.position = (*sources)[i].coord, mean_z += l.position.z;
    m.lights.push_back(l);
    used.push_back(i);
  }
  if (used.empty()) return failed(o.folder.string() + ": no usable photographs");
  if (!directional) m.domain.origin = {0.0, 0.0, mean_z / double(used.size())};
  m.capture_plan = !o.lights.empty() ? o.lights_source
                                     : (!o.lp.empty()    ? o.lp
                                        : !o.csv.empty() ? o.csv
                                                         : o.plan)
                                           .filename()
                                           .string();
  m.capture_device = "vlight capture ingest";
  m.capture_created = created;
  m.provenance["folder"] = o.folder.string();
  m.provenance["colorspace"] = color->description();
  m.provenance["ambient"] =
      o.ambient.empty() ? std::string("the mean of the images") : o.ambient.filename().string();
  if (o.normalize_exposure) m.provenance["exposure"] = "normalised to " + (*sources)[ref].name;
  for (size_t k = 0; k < used.size(); ++k)
    m.provenance["source." + std::to_string(k)] = (*sources)[used[k]].name;
  auto writer = lightfield::PackageWriter::begin(destination, m);
  if (!writer) return failed(writer.message());
  for (size_t k = 0; k < used.size(); ++k)
    if (Status s = writer->add_image_file(int(k), converted[used[k]]); !s)
      return failed(s.message());
  if (ambient_full) {
    Image a = *ambient_full;
    if (a.width != out_w || a.height != out_h) a = lightfield::resize(a, out_w, out_h);
    if (Status s = writer->set_ambient(a); !s) return failed(s.message());
  } else {
    // No ambient photograph: the mean of the images (the "dim average" Package::ambient() would
    // otherwise compute from every image at every start), stored once.
    Image mean(out_w, out_h, 3);
    for (size_t k = 0; k < used.size(); ++k) {
      auto img = lightfield::read_image(converted[used[k]]);
      if (!img) return failed(img.message());
      for (size_t p = 0; p < mean.pixels.size() && p < img->pixels.size(); ++p)
        if (std::isfinite(img->pixels[p])) mean.pixels[p] += img->pixels[p];
    }
    for (float& v : mean.pixels) v /= float(used.size());
    if (Status s = writer->set_ambient(mean); !s) return failed(s.message());
  }
  if (Status s = writer->commit(); !s) return failed(s.message());
  fs::remove_all(work, ec);
  report.images = int(used.size());
  report.reused = reused;
  return report;
}

}  // namespace vlight::capture
