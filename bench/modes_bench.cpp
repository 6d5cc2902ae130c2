// The geometry-based modes, ms per frame at 1280x720, beside the VV mode (image-based
// relighting) in the same run. A frame: the shadow image Ml from the light, S (the world lit by
// the light), K, M (Ml projected, Fig. 6) and Eq. 1. The view's G-buffer is built once (Pv still).
//   planar: a world of two planes (the homography path, no ray tracer)
//   mesh:   the same planes, a box and an OBJ mesh (a 16k-triangle sphere) as virtual objects
//           (Embree; the virtual objects join Ml)
// The real object (RV rigid, VR) is the same OBJ sphere; Ml is 512 x 512; the filmed frame
// (RV non-rigid) 640 x 480. Each mode's producer (producers.h) is run by one FrameDriver, as the
// runner does.
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <thread>

#include "vlight/lightfield/package.h"
#include "vlight/lightfield/relighter.h"
#include "vlight/modes/modes.h"
#include "vlight/modes/producers.h"

namespace {
namespace fs = std::filesystem;
using namespace vlight;
using namespace vlight::lightfield;
using namespace vlight::modes;

constexpr int kW = 1280, kH = 720;

struct Data {
  fs::path dir = fs::temp_directory_path() / ("vlight-modes-bench-" + std::to_string(::getpid()));
  std::unique_ptr<RealObject> object;
  std::unique_ptr<World> planar, mesh;
  Data() {
    fs::create_directories(dir);
    {  // a UV sphere of radius 0.1 m, 64 x 128 segments
      std::ofstream o(dir / "sphere.obj");
      const int rings = 64, seg = 128;
      for (int i = 0; i <= rings; ++i)
        for (int j = 0; j < seg; ++j) {
          const double th = M_PI * i / rings, ph = 2 * M_PI * j / seg;
          o << "v " << 0.1 * std::sin(th) * std::cos(ph) << " " << 0.1 * std::cos(th) << " "
            << 0.1 * std::sin(th) * std::sin(ph) << "\n";
        }
      auto idx = [&](int i, int j) { return i * seg + (j % seg) + 1; };
      for (int i = 0; i < rings; ++i)
        for (int j = 0; j < seg; ++j)
          o << "f " << idx(i, j) << " " << idx(i + 1, j) << " " << idx(i + 1, j + 1) << "\nf "
            << idx(i, j) << " " << idx(i + 1, j + 1) << " " << idx(i, j + 1) << "\n";
    }
    object = std::make_unique<RealObject>(std::move(*RealObject::load(dir / "sphere.obj")));
    capture::Scene s;
    s.camera = Camera::from_fov(kW, kH, 40.0);
    s.light_intensity = 4.0;
    s.materials.push_back({});
    capture::Shape wall;
    wall.kind = capture::Shape::Kind::kPlane;
    wall.center = {0, 0, 2.2};
    wall.normal = {0, 0, -1};
    wall.size = {2, 2, 1};
    capture::Shape floor = wall;
    floor.center = {0, 0.4, 1.6};
    floor.normal = {0, -1, 0};
    floor.size = {2, 0.8, 1};
    s.shapes = {wall, floor};
    planar = std::make_unique<World>(std::move(*World::create(s, 0.05)));
    capture::Shape box;
    box.kind = capture::Shape::Kind::kBox;
    box.center = {0.3, 0.3, 1.8};
    box.size = {0.08, 0.1, 0.08};
    capture::Shape ball;
    ball.kind = capture::Shape::Kind::kMesh;
    ball.file = dir / "sphere.obj";
    ball.center = {-0.3, 0.25, 1.8};
    s.shapes.push_back(box);
    s.shapes.push_back(ball);
    mesh = std::make_unique<World>(std::move(*World::create(s, 0.05)));
  }
  ~Data() { fs::remove_all(dir); }
  const World& world(int64_t which) const { return which ? *mesh : *planar; }
};

Data& data() {
  static Data d;
  return d;
}

VirtualLight light_for(int frame) {
  VirtualLight l;
  const double a = 0.05 * frame;
  l.position = {0.1 * std::cos(a), 0.1 * std::sin(a), 0.6};
  l.direction = glm::normalize(glm::dvec3(0, 0.1, 1.8) - l.position);
  l.cone_half_angle_deg = 30.0;
  return l;
}

void counters(benchmark::State& state) {
  state.counters["fps"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["cores"] = double(std::thread::hardware_concurrency());
}

void BM_RvRigid(benchmark::State& state) {
  const World& w = data().world(state.range(0));
  ShadowOptions o;
  int f = 0;
  FrameLayers L;
  ShadowImage Ml;
  WorldFrame producer(w);
  producer.set_shadow(&Ml);
  FrameDriver driver;
  for (auto _ : state) {
    const VirtualLight l = light_for(f++);
    ObjectPose pose;
    pose.position = l.position + 0.9 * l.direction;
    Ml = rigid_shadow(w, *data().object, pose, l, o);
    (void)driver.render_layers(producer, l, o.ambient_t, &L);
    benchmark::DoNotOptimize(L.I.pixels.data());
  }
  counters(state);
}

void BM_RvFilmed(benchmark::State& state) {
  const World& w = data().world(state.range(0));
  ShadowOptions o;
  const Camera cam = Camera::from_fov(640, 480, 50.0);
  Image frame(640, 480, 3, 0.9f);
  for (int y = 180; y < 300; ++y)
    for (int x = 260; x < 380; ++x)
      for (int c = 0; c < 3; ++c) frame.at(x, y, c) = 0.05f;
  int f = 0;
  FrameLayers L;
  ShadowImage Ml;
  WorldFrame producer(w);
  producer.set_shadow(&Ml);
  FrameDriver driver;
  for (auto _ : state) {
    const VirtualLight l = light_for(f++);
    Ml = filmed_shadow(w, cam, l, frame, o);
    (void)driver.render_layers(producer, l, o.ambient_t, &L);
    benchmark::DoNotOptimize(L.I.pixels.data());
  }
  counters(state);
}

void BM_VrProjectorFrame(benchmark::State& state) {
  auto pr =
      parse_projector(R"({"width": 1280, "height": 720, "fov_y_deg": 40, "position": [0, 0, 0.6],
                                 "direction": [0, 0.05, 1], "cone_deg": 30})",
                      "bench");
  int f = 0;
  ProjectorFrame producer(*data().object, double(state.range(0)));
  producer.set_projector(*pr);
  FrameDriver driver;
  Image frame;
  for (auto _ : state) {
    ObjectPose pose;
    pose.position = {0.05 * std::cos(0.05 * f), 0.05 * std::sin(0.05 * f), 1.5};
    ++f;
    producer.set_pose(pose);
    (void)driver.render(producer, pr->light, 0.0, &frame);
    benchmark::DoNotOptimize(frame.pixels.data());
  }
  counters(state);
}

void BM_VrSimulatedRoom(benchmark::State& state) {
  const World& w = data().world(state.range(0));
  auto pr =
      parse_projector(R"({"width": 1280, "height": 720, "fov_y_deg": 40, "position": [0, 0, 0.6],
                                 "direction": [0, 0.05, 1], "cone_deg": 30})",
                      "bench");
  ObjectPose pose;
  pose.position = {0, 0, 1.5};
  const Image frame = projector_frame(*pr, *data().object, pose, 0);
  FrameLayers L;
  ShadowImage Ml;
  WorldFrame producer(w);
  producer.set_shadow(&Ml);
  producer.set_frustum(&pr->camera);
  FrameDriver driver;
  for (auto _ : state) {
    frame_as_light(*pr, frame, &Ml);
    (void)driver.render_layers(producer, pr->light, 0.25, &L);
    benchmark::DoNotOptimize(L.I.pixels.data());
  }
  counters(state);
}

// VV beside them: the relighter's whole frame (knn:4, a cone, t = 0.25) on a 1280x720 package
// of 9 smooth images.
void BM_VV(benchmark::State& state) {
  static const fs::path dir = data().dir / "vv.vlight";
  static std::unique_ptr<Package> pkg = [] {
    Manifest m;
    m.camera = Camera::from_fov(kW, kH, 40.0);
    m.capture_device = "bench";
    m.capture_created = "2026-01-01T00:00:00Z";
    for (int i = 0; i < 9; ++i) {
      LightSample s;
      s.id = i;
      s.position = {0.2 * (i % 3 - 1), 0.2 * (i / 3 - 1), 0};
      m.lights.push_back(s);
    }
    auto w = PackageWriter::begin(dir, m);
    for (int i = 0; i < 9; ++i) {
      Image img(kW, kH, 3);
      for (int y = 0; y < kH; ++y)
        for (int x = 0; x < kW; ++x)
          for (int c = 0; c < 3; ++c)
            img.at(x, y, c) = 0.3f + 0.2f * std::sin(0.01f * x * (i + 1) + c) * std::cos(0.01f * y);
      (void)w->add_image(i, img);
    }
    (void)w->commit();
    return std::make_unique<Package>(std::move(*Package::open(dir)));
  }();
  RelightOptions o;
  o.method = *parse_method("knn:4");
  o.ambient_t = 0.25;
  auto r = Relighter::create(*pkg, o);
  Image out;
  for (int i = 0; i < pkg->size(); ++i) (void)pkg->image(i);  // read once, outside the timing
  (void)pkg->ambient();
  int f = 0;
  for (auto _ : state) {
    auto info = r->render(light_for(f++), &out);
    benchmark::DoNotOptimize(out.pixels.data());
  }
  counters(state);
}

BENCHMARK(BM_RvRigid)
    ->ArgName("mesh_world")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_RvFilmed)
    ->ArgName("mesh_world")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_VrProjectorFrame)
    ->ArgName("soft_edge_px")
    ->Arg(0)
    ->Arg(8)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_VrSimulatedRoom)
    ->ArgName("mesh_world")
    ->Arg(0)
    ->Arg(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_VV)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
