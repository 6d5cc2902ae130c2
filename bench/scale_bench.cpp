// Scale (issue 14): packages of 128, 1,024, 4,096 and 10,000 lights at 160x120 and 640x480, a
// square grid of point lights 1 m across. Each light's photograph is one of 16 distinct images
// (moving soft blobs, ZIP-compressed EXR) hard-linked into the package, so that 10^4 lights fit
// any disk; every file is still listed, hashed and checked on its own (the page cache serves the
// repeats: check throughput is an upper bound for a cold disk). One iteration per case measures,
// in one process, with the figures as counters:
//   open_ms        Package::open (manifest, every file's size) + Relighter::create (the grid)
//   first_ms       the first frame (delaunay, three images read, hashed and decoded in it)
//   path_ms        mean frame time along a 50-pose path across the grid, with render --path's
//                  read-ahead (Relighter::prefetch of the next two poses while one renders)
//   path_loaded    images in the cache after the path
//   rss_MB         resident memory after the path (this process: earlier cases' pages freed)
//   bound_MB       range(2) > 0, the cache budget in MB: the bound on that, budget +
//                  1.15 x the images one frame needs + 64 MB
//   check_MBps     vlight check's throughput over the package's listed bytes, all cores
#include <benchmark/benchmark.h>
#include <tbb/task_group.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "vlight/lightfield/image.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/relighter.h"
#include "vlight/viewer/session.h"

namespace {
using namespace vlight::lightfield;
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

double rss_mb() {
  std::ifstream statm("/proc/self/statm");
  long pages = 0, resident = 0;
  statm >> pages >> resident;
  return double(resident) * double(sysconf(_SC_PAGESIZE)) / (1024.0 * 1024.0);
}

// The package of n lights at w x h, made once per process and removed at exit.
struct ScalePackage {
  fs::path dir;
  bool ok = false;
  uint64_t bytes = 0;
  ScalePackage(int n, int w, int h) {
    dir = fs::temp_directory_path() / ("vlight-bench-scale-" + std::to_string(::getpid()) + "-" +
                                       std::to_string(n) + "-" + std::to_string(w));
    fs::create_directories(dir / "src");
    constexpr int kDistinct = 16;
    for (int k = 0; k < kDistinct; ++k) {
      Image img(w, h, 3);
      const double cx = w * (0.2 + 0.6 * k / kDistinct), cy = h * (0.5 + 0.2 * std::sin(k));
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          const double r2 = ((x - cx) * (x - cx) + (y - cy) * (y - cy)) / (0.02 * w * w);
          for (int c = 0; c < 3; ++c)
            img.at(x, y, c) = float(0.1 + 0.8 * std::exp(-r2) * (1.0 - 0.2 * c));
        }
      if (!write_exr(dir / "src" / (std::to_string(k) + ".exr"), img)) return;
    }
    Manifest m;
    m.camera = Camera::from_fov(w, h, 40.0);
    const int side = int(std::ceil(std::sqrt(double(n))));
    for (int i = 0; i < n; ++i) {
      LightSample s;
      s.position = {(i % side) / double(side - 1) - 0.5, (i / side) / double(side - 1) - 0.5, 0.0};
      m.lights.push_back(s);
    }
    auto writer = PackageWriter::begin(dir / "p.vlight", m);
    if (!writer) return;
    // An ambient view, as ingest and synth store (without one, the ambient term is the mean of
    // every image, read once: minutes at 10^4 lights of 1920x1080).
    if (!writer->set_ambient(Image(w, h, 3, 0.05f))) return;
    for (int i = 0; i < n; ++i)
      if (!writer->add_image_file(i, dir / "src" / (std::to_string(i % kDistinct) + ".exr")))
        return;
    if (!writer->commit()) return;
    auto p = Package::open(dir / "p.vlight");
    if (!p) return;
    for (const LightSample& l : p->manifest().lights) bytes += l.bytes;
    ok = true;
  }
  ~ScalePackage() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};

void BM_Scale(benchmark::State& state) {
  const int n = int(state.range(0)), w = int(state.range(1)), h = w * 3 / 4;
  static std::map<std::pair<int, int>, std::unique_ptr<ScalePackage>> made;
  auto& sp = made[{n, w}];
  if (!sp) sp = std::make_unique<ScalePackage>(n, w, h);
  if (!sp->ok) {
    state.SkipWithError("the package could not be made");
    return;
  }
  for (auto _ : state) {
    auto t0 = Clock::now();
    auto package = Package::open(sp->dir / "p.vlight");
    if (!package) {
      state.SkipWithError(package.message().c_str());
      return;
    }
    const double budget_mb = double(state.range(2));
    package->set_cache_budget(uint64_t(budget_mb * 1e6));
    RelightOptions o;
    o.method = *parse_method("delaunay");
    o.ambient_t = 0.0;
    auto relighter = Relighter::create(*package, o);
    if (!relighter) {
      state.SkipWithError(relighter.message().c_str());
      return;
    }
    const double open_ms = ms_since(t0);
    VirtualLight l;
    l.position = {-0.4, -0.35, 0.0};
    l.direction = {0.0, 0.0, 1.0};
    Image out;
    t0 = Clock::now();
    if (!relighter->render(l, &out)) return state.SkipWithError("render failed");
    const double first_ms = ms_since(t0);
    // 50 poses along a diagonal with a wobble: 0.8 m of travel through the grid.
    constexpr int kPoses = 50;
    std::vector<VirtualLight> poses(kPoses, l);
    for (int i = 0; i < kPoses; ++i) {
      const double t = double(i) / (kPoses - 1);
      poses[size_t(i)].position = {-0.4 + 0.8 * t, -0.35 + 0.7 * t + 0.05 * std::sin(12 * t), 0.0};
    }
    tbb::task_group ahead;
    t0 = Clock::now();
    for (int i = 0; i < kPoses; ++i) {
      ahead.wait();
      ahead.run([&, i] {
        for (int p = i + 1; p <= std::min(kPoses - 1, i + 2); ++p)
          relighter->prefetch(poses[size_t(p)]);
      });
      if (!relighter->render(poses[size_t(i)], &out)) {
        ahead.wait();
        return state.SkipWithError("render failed");
      }
    }
    ahead.wait();
    const double path_ms = ms_since(t0) / kPoses;
    int loaded = 0;
    for (int i = 0; i < package->size(); ++i) loaded += package->is_loaded(i);
    const double rss = rss_mb();
    t0 = Clock::now();
    const auto problems = check_package(sp->dir / "p.vlight");
    const double check_s = ms_since(t0) / 1000.0;
    if (!problems.empty()) return state.SkipWithError(problems[0].what.c_str());
    state.counters["open_ms"] = open_ms;
    state.counters["first_ms"] = first_ms;
    state.counters["path_ms"] = path_ms;
    state.counters["path_loaded"] = loaded;
    state.counters["rss_MB"] = rss;
    state.counters["check_MBps"] = double(sp->bytes) / 1e6 / check_s;
    state.counters["package_MB"] = double(sp->bytes) / 1e6;
    if (budget_mb > 0)  // delaunay: three images a frame
      state.counters["bound_MB"] = budget_mb + 1.15 * 3 * double(package->image_bytes()) / 1e6 + 64;
  }
  state.counters["cores"] = double(std::thread::hardware_concurrency());
  state.SetLabel(std::to_string(n) + " lights, " + std::to_string(w) + "x" + std::to_string(h) +
                 (state.range(2) ? ", cache " + std::to_string(state.range(2)) + " MB" : ""));
}
BENCHMARK(BM_Scale)
    ->ArgsProduct({{128, 1024, 4096, 10000}, {160, 640}, {0}})
    ->Args({4096, 640, 32})
    ->Args({10000, 640, 32})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// vlight view on 10^4 lights at 1920x1080 (12 MB an image, 124 GB in all) within a 4 GB
// budget, window-free (ViewerSession, as the window drives it): the session's open, then 300
// frames at 60 Hz (one every 16.7 ms, as a display paces them) of a light crossing the grid at
// 2 mm a frame (12 cm/s); frame times (median, 95th percentile, worst), frames that used
// stand-ins, the images held and RSS at the end.
void BM_ScaleView(benchmark::State& state) {
  const int n = int(state.range(0)), w = int(state.range(1)), h = int(state.range(2));
  static std::unique_ptr<ScalePackage> sp;
  if (!sp) sp = std::make_unique<ScalePackage>(n, w, h);
  if (!sp->ok) {
    state.SkipWithError("the package could not be made");
    return;
  }
  for (auto _ : state) {
    vlight::viewer::ViewerOptions o;
    o.package = sp->dir / "p.vlight";
    o.methods = {"delaunay"};
    o.cache_budget = uint64_t(state.range(3)) * 1000000;
    o.position = glm::dvec3(-0.3, -0.3, 0.0);
    auto t0 = Clock::now();
    auto session = vlight::viewer::ViewerSession::open(o);
    if (!session) return state.SkipWithError(session.message().c_str());
    const double open_ms = ms_since(t0);
    std::vector<double> ms;
    int with_stand_ins = 0;
    constexpr int kFrames = 300;
    const auto start = Clock::now();
    for (int i = 0; i < kFrames; ++i) {
      std::this_thread::sleep_until(start + std::chrono::microseconds(16667 * i));
      const double t = double(i) / (kFrames - 1);
      (*session)->controller().set_pose(glm::dvec3(-0.3 + 0.6 * t, -0.3 + 0.5 * t, 0.0),
                                        glm::dvec3(0, 0, 1), std::nullopt);
      t0 = Clock::now();
      auto changed = (*session)->step();
      if (!changed) return state.SkipWithError(changed.message().c_str());
      ms.push_back(ms_since(t0));
      with_stand_ins += !(*session)->report().info.stand_ins.empty();
    }
    std::sort(ms.begin(), ms.end());
    state.counters["open_ms"] = open_ms;
    state.counters["frame_p50_ms"] = ms[ms.size() / 2];
    state.counters["frame_p95_ms"] = ms[ms.size() * 95 / 100];
    state.counters["frame_max_ms"] = ms.back();
    state.counters["stand_in_frames"] = with_stand_ins;
    state.counters["held"] = (*session)->report().loaded;
    state.counters["rss_MB"] = rss_mb();
  }
  state.SetLabel(std::to_string(n) + " lights, " + std::to_string(w) + "x" + std::to_string(h) +
                 ", vlight view, cache " + std::to_string(state.range(3)) + " MB");
}
BENCHMARK(BM_ScaleView)
    ->Args({10000, 1920, 1080, 4000})
    ->Iterations(1)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
