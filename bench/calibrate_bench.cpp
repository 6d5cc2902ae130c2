// capture calibrate's time per photograph at 1920 x 1080 (issue 16; target <= 20 ms on 2 cores):
// 128 photographs (the paper's plan) of two black spheres (radius 90 px) on a lit background with a
// highlight each, from half-float EXR files (reading included, as the command runs) and from memory
// (the calibration's own work: mean and maximum, outlines, highlights, rays).
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "vlight/capture/calibrate.h"
#include "vlight/lightfield/image.h"

namespace {
namespace fs = std::filesystem;
using vlight::lightfield::Image;

constexpr int kPhotos = 128, kWidth = 1920, kHeight = 1080;

struct Photos {
  fs::path dir;
  std::vector<fs::path> files;
  std::vector<Image> images;
  std::vector<std::string> names;
  Photos() {
    dir = fs::temp_directory_path() / ("vlight-calibrate-bench-" + std::to_string(::getpid()));
    fs::create_directories(dir);
    const double cx[2] = {400, 1520}, cy = 300, r = 90;
    for (int i = 0; i < kPhotos; ++i) {
      Image img(kWidth, kHeight, 3);
      const double a = 2 * M_PI * i / kPhotos, d = 0.3 * r;
      for (int y = 0; y < kHeight; ++y)
        for (int x = 0; x < kWidth; ++x) {
          double v = 0.4 + 0.1 * std::sin(0.004 * x) * std::cos(0.003 * y);
          for (int s = 0; s < 2; ++s) {
            const double dx = x + 0.5 - cx[s], dy = y + 0.5 - cy;
            const double e = std::sqrt(dx * dx + dy * dy) - r;  // a 1-pixel antialiased edge
            const double inside = std::clamp(0.5 - e, 0.0, 1.0);
            const double hx = dx - d * std::cos(a), hy = dy - d * std::sin(a);
            v = v * (1 - inside) + inside * (0.01 + 6.0 * std::exp(-(hx * hx + hy * hy) / 8.0));
          }
          for (int c = 0; c < 3; ++c) img.at(x, y, c) = float(v);
        }
      char name[32];
      std::snprintf(name, sizeof name, "%03d.exr", i);
      files.push_back(dir / name);
      names.push_back(name);
      (void)vlight::lightfield::write_exr(files.back(), img);
      images.push_back(std::move(img));
    }
  }
  ~Photos() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

Photos& photos() {
  static Photos p;
  return p;
}

vlight::capture::CalibrateOptions options() {
  vlight::capture::CalibrateOptions o;
  o.progress = false;
  o.camera = vlight::lightfield::Camera::from_fov(kWidth, kHeight, 40.0);
  // Directions: the drawn highlights are not one light's mirror images on both spheres.
  return o;
}

// Per photograph: the counter "photo" is seconds per photograph.
void BM_CalibrateFiles(benchmark::State& state) {
  Photos& p = photos();
  for (auto _ : state) {
    auto cal = vlight::capture::calibrate(p.files, options());
    if (!cal || cal->lights.size() != size_t(kPhotos)) {
      state.SkipWithError(
          (cal ? std::to_string(cal->lights.size()) + " lights" : cal.message()).c_str());
      break;
    }
  }
  state.counters["photo"] = benchmark::Counter(
      kPhotos, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_CalibrateFiles)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

void BM_CalibrateImages(benchmark::State& state) {
  Photos& p = photos();
  for (auto _ : state) {
    auto cal = vlight::capture::calibrate_images(p.images, p.names, options());
    if (!cal || cal->lights.size() != size_t(kPhotos)) {
      state.SkipWithError(
          (cal ? std::to_string(cal->lights.size()) + " lights" : cal.message()).c_str());
      break;
    }
  }
  state.counters["photo"] = benchmark::Counter(
      kPhotos, benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_CalibrateImages)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(2.0);

}  // namespace

BENCHMARK_MAIN();
