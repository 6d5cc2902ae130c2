// The interactive viewer (`vlight view`), whole frames: GLFW events, the session's CPU render,
// display conversion, texture upload, draw, the ImGui overlay (on, as a user sees it) and swap.
//  BM_ViewerFps:  frames per second at 1280x720 and 1920x1080 for k = 1 (nearest) and k = 4
//                 (knn:4), args {width, height, k}; a looping 240-pose path moves the light every
//                 frame, so every frame is re-rendered. Counters: fps, the medians of the frame's
//                 parts (step = selection + CPU render, upload = display conversion + texture
//                 upload, draw = draw + overlay + swap) and the cores.
//  BM_OscToFrame: from sending an OSC `/vlight/light` packet (UDP, loopback) to the end of the
//                 first frame that shows its pose, 1280x720, knn:4, no path; frames = the mean
//                 number of frames that took.
// Run under Xvfb with -noreset (a server that resets between cases can refuse the next one).
// Packages: 9 smooth procedural images on a 3x3 grid (0.2 m pitch), written once per resolution
// to a temporary directory removed at exit; cone 25 deg, ambient t 0.25, all images loaded before
// timing. Written for Xvfb (-screen 0 2048x1280x24, so the window is the frame's size) with Mesa
// llvmpipe on 2 cores. Without a display every case is skipped with the reason (exit status 0).
#include <benchmark/benchmark.h>
#include <lo/lo.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "vlight/lightfield/package.h"
#include "vlight/lightfield/pose_path.h"
#include "vlight/viewer/osc.h"
#include "vlight/viewer/window.h"

namespace {
namespace fs = std::filesystem;
namespace lf = vlight::lightfield;
using vlight::Status;
using vlight::viewer::Viewer;
using vlight::viewer::ViewerOptions;

const glm::dvec3 kObject{0.0, 0.0, 1.8};  // LightDomain's default object centre

// A package of width x height and a pose path around the grid centre, in a temporary directory.
struct BenchPackage {
  fs::path dir, package, path;
  BenchPackage(int w, int h) {
    dir = fs::temp_directory_path() / ("vlight-viewer-bench-" + std::to_string(::getpid()) + "-" +
                                       std::to_string(w) + "x" + std::to_string(h));
    fs::create_directories(dir);
    package = dir / "package";
    path = dir / "path.csv";
    lf::Manifest m;
    m.camera = lf::Camera::from_fov(w, h, 20.0);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 3; ++x) {
        lf::LightSample s;
        s.position = {(x - 1) * 0.2, (y - 1) * 0.2, 0.0};
        m.lights.push_back(s);
      }
    auto writer = lf::PackageWriter::begin(package, m);
    if (!writer) return;
    for (int i = 0; i < 9; ++i) {
      // Smooth and separable: a light-dependent ripple across x times a shading term down y.
      std::vector<float> row(size_t(w) * 3), col(h);
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c)
          row[size_t(x) * 3 + c] = 0.5f + 0.4f * std::sin(0.01f * (x + i * 37) + c);
      for (int y = 0; y < h; ++y) col[y] = 0.6f + 0.4f * std::cos(0.013f * y + 0.5f * i);
      lf::Image img(w, h, 3);
      for (int y = 0; y < h; ++y)
        for (size_t j = 0; j < row.size(); ++j) img.row(y)[j] = row[j] * col[y];
      if (!writer->add_image(i, img)) return;
    }
    if (!writer->commit()) return;
    // 240 poses on a 0.1 m circle around the grid centre, 0.6 m out, each aimed at the object.
    std::vector<lf::VirtualLight> poses(240);
    for (size_t i = 0; i < poses.size(); ++i) {
      const double a = 2.0 * M_PI * double(i) / double(poses.size());
      poses[i].position = {0.1 * std::cos(a), 0.1 * std::sin(a), 0.6};
      poses[i].direction = glm::normalize(kObject - poses[i].position);
      poses[i].cone_half_angle_deg = 25.0;
    }
    (void)lf::write_pose_path(path, poses);
  }
  ~BenchPackage() { fs::remove_all(dir); }
};

const BenchPackage& bench_package(int w, int h) {
  static std::map<std::pair<int, int>, std::unique_ptr<BenchPackage>> packages;
  auto& p = packages[{w, h}];
  if (!p) p = std::make_unique<BenchPackage>(w, h);
  return *p;
}

double median_of_last(const std::vector<double>& v, size_t n) {
  std::vector<double> t(v.end() - std::ptrdiff_t(std::min(n, v.size())), v.end());
  if (t.empty()) return 0.0;
  std::nth_element(t.begin(), t.begin() + t.size() / 2, t.end());
  return t[t.size() / 2];
}

// Opens the viewer, loads every image and warms up; nullptr (and the case skipped) on failure.
std::unique_ptr<Viewer> open_viewer(benchmark::State& state, const ViewerOptions& o, int w, int h) {
  auto v = Viewer::open(o);
  if (!v) {
    state.SkipWithError(v.message().c_str());
    return nullptr;
  }
  (*v)->session().wait_ready();
  for (int i = 0; i < 10; ++i)
    if (Status s = (*v)->frame(); !s) {
      state.SkipWithError(s.message().c_str());
      return nullptr;
    }
  const auto st = (*v)->stats();
  if (st.window_width != w || st.window_height != h) {
    const std::string why = "window is " + std::to_string(st.window_width) + "x" +
                            std::to_string(st.window_height) +
                            ", not the frame's size (run under a 2048x1280 Xvfb screen)";
    state.SkipWithError(why.c_str());
    return nullptr;
  }
  return std::move(*v);
}

void BM_ViewerFps(benchmark::State& state) {
  const int w = int(state.range(0)), h = int(state.range(1)), k = int(state.range(2));
  const BenchPackage& pkg = bench_package(w, h);
  ViewerOptions o;
  o.package = pkg.package;
  o.methods = {k == 1 ? "nearest" : "knn:" + std::to_string(k)};
  o.path = pkg.path;
  o.cone_deg = 25.0;
  o.ambient_t = 0.25;
  o.overlay = true;
  o.background_loading = true;
  auto viewer = open_viewer(state, o, w, h);
  if (!viewer) return;
  const uint64_t rendered0 = viewer->session().report().rendered;
  for (auto _ : state)
    if (Status s = viewer->frame(); !s) {
      state.SkipWithError(s.message().c_str());
      return;
    }
  const uint64_t n = state.iterations();
  const auto& report = viewer->session().report();
  if (report.rendered - rendered0 != n) {
    const std::string why = "re-rendered " + std::to_string(report.rendered - rendered0) + " of " +
                            std::to_string(n) + " frames; the pose came from '" +
                            report.pose_source + "'";
    state.SkipWithError(why.c_str());
    return;
  }
  const auto& t = viewer->times();
  state.counters["fps"] = benchmark::Counter(double(n), benchmark::Counter::kIsRate);
  state.counters["step_ms"] = median_of_last(t.step_ms, n);
  state.counters["upload_ms"] = median_of_last(t.upload_ms, n);
  state.counters["draw_ms"] = median_of_last(t.draw_ms, n);
  state.counters["cores"] = double(std::thread::hardware_concurrency());
  state.SetLabel(viewer->stats().gl_renderer);
}

void BM_OscToFrame(benchmark::State& state) {
  const int w = 1280, h = 720;
  ViewerOptions o;
  o.package = bench_package(w, h).package;
  o.methods = {"knn:4"};
  o.osc_port = 0;
  o.cone_deg = 25.0;
  o.ambient_t = 0.25;
  o.overlay = true;
  o.background_loading = true;
  auto viewer = open_viewer(state, o, w, h);
  if (!viewer) return;
  const std::string port = std::to_string(viewer->session().report().osc_port);
  lo_address to = lo_address_new("127.0.0.1", port.c_str());
  const glm::dvec3 poses[2] = {{0.05, -0.03, 0.5}, {-0.06, 0.04, 0.6}};
  int64_t frames = 0, sent = 0;
  for (auto _ : state) {
    const glm::vec3 p(poses[sent++ % 2]);
    const glm::vec3 d(glm::normalize(kObject - glm::dvec3(p)));
    const auto t0 = std::chrono::steady_clock::now();
    lo_send(to, vlight::viewer::kOscLightPath, "fffffff", p.x, p.y, p.z, d.x, d.y, d.z, 25.0f);
    bool shown = false;
    std::string error;
    for (int i = 0; i < 1000 && !shown && error.empty(); ++i) {
      if (Status s = viewer->frame(); !s) error = s.message();
      ++frames;
      const glm::dvec3 shown_at = viewer->session().report().light.position;
      shown = glm::all(glm::lessThan(glm::abs(shown_at - glm::dvec3(p)), glm::dvec3(1e-5)));
    }
    state.SetIterationTime(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    if (!shown) {
      state.SkipWithError(error.empty() ? "the sent pose was not shown within 1000 frames"
                                        : error.c_str());
      break;
    }
  }
  lo_address_free(to);
  state.counters["frames"] = benchmark::Counter(double(frames), benchmark::Counter::kAvgIterations);
  state.counters["cores"] = double(std::thread::hardware_concurrency());
}

}  // namespace

// Fixed iteration counts: each case opens its one Viewer once (GLFW allows one at a time).
BENCHMARK(BM_ViewerFps)
    ->Args({1280, 720, 1})
    ->Args({1280, 720, 4})
    ->Args({1920, 1080, 1})
    ->Args({1920, 1080, 4})
    ->Iterations(120)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_OscToFrame)->Iterations(60)->UseManualTime()->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
