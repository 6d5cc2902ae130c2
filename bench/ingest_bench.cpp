// Ingest throughput (images/s, MB/s of photographs read) beside oiiotool converting the same
// JPEGs to half-float EXR, measured in the same run. Target: >= 0.9x oiiotool's rate.
// 24 synthetic 1920x1080 JPEGs (quality 90) with an .lp file, in a temporary folder.
#include <OpenImageIO/imageio.h>
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <thread>

#include "vlight/capture/ingest.h"

namespace {
namespace fs = std::filesystem;

constexpr int kImages = 24, kWidth = 1920, kHeight = 1080;

struct Photos {
  fs::path dir;
  double bytes = 0;
  Photos() {
    dir = fs::temp_directory_path() / ("vlight-ingest-bench-" + std::to_string(::getpid()));
    fs::create_directories(dir / "photos");
    std::mt19937 r(5);
    std::vector<unsigned char> px(size_t(kWidth) * kHeight * 3);
    std::string lp = std::to_string(kImages) + "\n";
    for (int i = 0; i < kImages; ++i) {
      for (int y = 0; y < kHeight; ++y)
        for (int x = 0; x < kWidth; ++x)
          for (int c = 0; c < 3; ++c)
            px[(size_t(y) * kWidth + x) * 3 + c] = (unsigned char)std::clamp(
                128.0 + 90.0 * std::sin(0.01 * x + 0.3 * i + c) * std::cos(0.013 * y) +
                    std::normal_distribution<double>(0, 6)(r),
                0.0, 255.0);
      char name[32];
      std::snprintf(name, sizeof(name), "img%02d.jpg", i);
      auto out = OIIO::ImageOutput::create("jpeg");
      OIIO::ImageSpec spec(kWidth, kHeight, 3, OIIO::TypeDesc::UINT8);
      spec.attribute("CompressionQuality", 90);
      out->open((dir / "photos" / name).string(), spec);
      out->write_image(OIIO::TypeDesc::UINT8, px.data());
      out->close();
      bytes += double(fs::file_size(dir / "photos" / name));
      const double a = 0.26 * i;
      lp += std::string(name) + " " + std::to_string(0.5 * std::cos(a)) + " " +
            std::to_string(0.5 * std::sin(a)) + " 0.8660254\n";
    }
    FILE* f = std::fopen((dir / "photos/dirs.lp").c_str(), "w");
    std::fputs(lp.c_str(), f);
    std::fclose(f);
  }
  ~Photos() { fs::remove_all(dir); }
};

Photos& photos() {
  static Photos p;
  return p;
}

void counters(benchmark::State& state) {
  state.counters["images_per_s"] =
      benchmark::Counter(double(kImages) * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["MBps"] =
      benchmark::Counter(photos().bytes / 1e6 * state.iterations(), benchmark::Counter::kIsRate);
  state.counters["cores"] = double(std::thread::hardware_concurrency());
}

void BM_VlightIngest(benchmark::State& state) {
  Photos& p = photos();
  vlight::capture::IngestOptions o;
  o.folder = p.dir / "photos";
  o.lp = p.dir / "photos/dirs.lp";
  o.progress = false;
  for (auto _ : state) {
    fs::remove_all(p.dir / "pkg.vlight");
    auto r = vlight::capture::ingest(o, p.dir / "pkg.vlight");
    if (!r.ok()) state.SkipWithError(r.message().c_str());
  }
  counters(state);
}

// oiiotool, one process for all files: read JPEG, write half-float ZIP EXR.
void BM_Oiiotool(benchmark::State& state) {
  Photos& p = photos();
  std::string cmd = "oiiotool --threads " + std::to_string(std::thread::hardware_concurrency());
  fs::create_directories(p.dir / "oiio");
  for (int i = 0; i < kImages; ++i) {
    char name[32];
    std::snprintf(name, sizeof(name), "img%02d", i);
    // Appended piecewise: GCC 12 warns falsely (-Wrestrict) on " " + std::string.
    cmd.append(" ").append((p.dir / "photos" / name).string()).append(".jpg");
    cmd.append(" -d half --compression zip -o ")
        .append((p.dir / "oiio" / name).string())
        .append(".exr");
  }
  for (auto _ : state)
    if (std::system(cmd.c_str()) != 0)
      state.SkipWithError("oiiotool failed (is openimageio-tools installed?)");
  counters(state);
}

}  // namespace

BENCHMARK(BM_Oiiotool)->Iterations(3)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_VlightIngest)->Iterations(3)->UseRealTime()->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
