// Blend kernel at 1920x1080 for k = 1, 2, 4, 8 beside the memory-bandwidth bound measured in the
// same run: a plain streaming read of the same k input images (and the same read plus the
// float output write), both on all cores with oneTBB. Also the whole per-frame path of the
// relighter (query, weights, blend, spot mask, ambient) on a 1080p package.
#include <benchmark/benchmark.h>
#if defined(__x86_64__)
#include <immintrin.h>
#endif
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_reduce.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <thread>

#include "vlight/lightfield/blend.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/reflectance_model.h"
#include "vlight/lightfield/relighter.h"

namespace {
using namespace vlight::lightfield;

constexpr int kWidth = 1920, kHeight = 1080;
constexpr size_t kElements = size_t(kWidth) * kHeight * 3;

const std::vector<std::vector<uint16_t>>& images() {
  static const std::vector<std::vector<uint16_t>> imgs = [] {
    std::vector<std::vector<uint16_t>> v(8, std::vector<uint16_t>(kElements));
    std::mt19937 r(7);
    for (auto& img : v)
      for (auto& h : img) h = float_to_half(std::uniform_real_distribution<float>(0, 1)(r));
    return v;
  }();
  return imgs;
}

void set_counters(benchmark::State& state, double bytes_per_frame) {
  // Time per frame is the Time column (ms); frames per second and bytes moved per second here.
  state.counters["fps"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["GBps"] = benchmark::Counter(bytes_per_frame * double(state.iterations()) / 1e9,
                                              benchmark::Counter::kIsRate);
  state.counters["cores"] = double(std::thread::hardware_concurrency());
}

void BM_Blend(benchmark::State& state) {
  const int k = int(state.range(0));
  std::vector<BlendInput> in(k);
  for (int i = 0; i < k; ++i) {
    in[i].pixels = images()[i].data();
    for (int c = 0; c < 3; ++c) in[i].weight[c] = 1.0f / k;
  }
  std::vector<float> out(kElements);
  for (auto _ : state) {
    blend(in.data(), k, kElements, out.data());
    benchmark::DoNotOptimize(out.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, double(k) * kElements * 2 + kElements * 4.0);
  state.SetLabel(blend_implementation());
}

// The bound: read the same k half-float images once, on all cores (AVX2 adds of 32 bytes;
// elsewhere 64-bit adds, which the compiler vectorises).
#if defined(__x86_64__)
__attribute__((target("avx2"))) uint64_t read_range(const std::vector<const uint16_t*>& src,
                                                    size_t begin, size_t end) {
  __m256i a = _mm256_setzero_si256();
  for (const uint16_t* s : src) {
    const __m256i* p = reinterpret_cast<const __m256i*>(s);
    for (size_t i = begin; i < end; ++i) a = _mm256_add_epi64(a, _mm256_loadu_si256(p + i));
  }
  alignas(32) uint64_t lanes[4];
  _mm256_store_si256(reinterpret_cast<__m256i*>(lanes), a);
  return lanes[0] + lanes[1] + lanes[2] + lanes[3];
}
#else
uint64_t read_range(const std::vector<const uint16_t*>& src, size_t begin, size_t end) {
  uint64_t a = 0;
  for (const uint16_t* s : src) {
    const uint64_t* p = reinterpret_cast<const uint64_t*>(s);
    for (size_t i = 4 * begin; i < 4 * end; ++i) a += p[i];
  }
  return a;
}
#endif

uint64_t stream_read(const std::vector<const uint16_t*>& src) {
  const size_t n = kElements * 2 / 32;  // 32-byte vectors per image
  return tbb::parallel_reduce(
      tbb::blocked_range<size_t>(0, n, 4096), uint64_t(0),
      [&](const tbb::blocked_range<size_t>& r, uint64_t acc) {
        return acc + read_range(src, r.begin(), r.end());
      },
      [](uint64_t a, uint64_t b) { return a + b; });
}

void BM_StreamReadBound(benchmark::State& state) {
  const int k = int(state.range(0));
  std::vector<const uint16_t*> src;
  for (int i = 0; i < k; ++i) src.push_back(images()[i].data());
  for (auto _ : state) benchmark::DoNotOptimize(stream_read(src));
  set_counters(state, double(k) * kElements * 2);
}

// Read the k inputs and write a float image of the same size as the blend's output.
#if defined(__x86_64__)
__attribute__((target("avx2"))) void read_write_range(const std::vector<const uint16_t*>& src,
                                                      float* out, size_t begin, size_t end) {
  for (size_t i = begin; i < end; ++i) {
    __m128i a = _mm_setzero_si128();
    for (const uint16_t* s : src)
      a = _mm_add_epi16(a, _mm_loadu_si128(reinterpret_cast<const __m128i*>(s) + i));
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out) + i, _mm256_cvtepu16_epi32(a));
  }
}
#else
void read_write_range(const std::vector<const uint16_t*>& src, float* out, size_t begin,
                      size_t end) {
  for (size_t i = 8 * begin; i < 8 * end; ++i) {
    uint16_t a = 0;
    for (const uint16_t* s : src) a = uint16_t(a + s[i]);
    reinterpret_cast<uint32_t*>(out)[i] = a;
  }
}
#endif

void stream_read_write(const std::vector<const uint16_t*>& src, float* out) {
  const size_t n = kElements / 8;  // 8 output floats = 16 input bytes per image
  tbb::parallel_for(
      tbb::blocked_range<size_t>(0, n, 4096),
      [&](const tbb::blocked_range<size_t>& r) { read_write_range(src, out, r.begin(), r.end()); });
}

void BM_StreamReadWriteBound(benchmark::State& state) {
  const int k = int(state.range(0));
  std::vector<const uint16_t*> src;
  for (int i = 0; i < k; ++i) src.push_back(images()[i].data());
  std::vector<float> out(kElements);
  for (auto _ : state) {
    stream_read_write(src, out.data());
    benchmark::ClobberMemory();
  }
  set_counters(state, double(k) * kElements * 2 + kElements * 4.0);
}

// The whole frame: a 1080p package of 9 smooth images (written once to a temporary directory).
struct FramePackage {
  std::filesystem::path dir;
  std::unique_ptr<Package> package;
  // With `depth`: a depth map of a ground 1.8 m away with a block 0.4 m tall on it (a fifth of
  // the frame across), for depth-shadows.
  explicit FramePackage(bool depth = false) {
    dir = std::filesystem::temp_directory_path() /
          ("vlight-bench-" + std::string(depth ? "depth-" : "") + std::to_string(::getpid()));
    Manifest m;
    m.camera = Camera::from_fov(kWidth, kHeight, 20.0);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 3; ++x) {
        LightSample s;
        s.position = {(x - 1) * 0.2, (y - 1) * 0.2, 0.0};
        m.lights.push_back(s);
      }
    auto w = PackageWriter::begin(dir, m);
    for (int i = 0; i < 9; ++i) {
      Image img(kWidth, kHeight, 3);
      for (int y = 0; y < kHeight; ++y)
        for (int x = 0; x < kWidth; ++x)
          for (int c = 0; c < 3; ++c)
            img.at(x, y, c) =
                0.5f + 0.4f * std::sin(0.01f * (x + i * 37) + c) * std::cos(0.013f * y);
      (void)w->add_image(i, img);
    }
    if (depth) {
      Image d(kWidth, kHeight, 1);
      for (int y = 0; y < kHeight; ++y)
        for (int x = 0; x < kWidth; ++x) {
          const glm::dvec3 r = m.camera.ray_direction_rig(x + 0.5, y + 0.5);
          const glm::dvec3 top = r * (1.4 / r.z);
          const bool block = std::abs(top.x) < 0.1 && std::abs(top.y) < 0.1;
          d.pixels[size_t(y) * kWidth + x] = float(glm::length(r * ((block ? 1.4 : 1.8) / r.z)));
        }
      (void)w->set_depth(d);
    }
    (void)w->commit();
    package = std::make_unique<Package>(std::move(*Package::open(dir)));
  }
  ~FramePackage() { std::filesystem::remove_all(dir); }
};

void BM_RenderFrame(benchmark::State& state) {
  static FramePackage fp;
  const int k = int(state.range(0));
  const bool cone = state.range(1) != 0;
  RelightOptions o;
  o.method = *parse_method(k == 1 ? "nearest" : "knn:" + std::to_string(k));
  o.ambient_t = 0.25;
  auto r = Relighter::create(*fp.package, o);
  VirtualLight l;
  l.position = {0.03, -0.05, 0.6};
  l.direction = {0.0, 0.0, 1.0};
  if (cone) l.cone_half_angle_deg = 20.0;
  Image out;
  (void)r->render(l, &out);  // loads the images
  for (auto _ : state) {
    l.position.x += 1e-6;  // a moving light
    auto info = r->render(l, &out);
    benchmark::DoNotOptimize(out.pixels.data());
  }
  set_counters(state, double(k + 1) * kElements * 2 + kElements * 4.0);
  state.SetLabel(cone ? "cone, t=0.25" : "omni, t=0.25");
}

// The methods side by side on the same off-plane flashlight frame (cone, t = 0.25): nearfield's
// budget is twice the paper's knn:4 selection; kernel blends all 9 images.
void BM_RenderMethod(benchmark::State& state) {
  static FramePackage fp;
  // The last four: knn:4 and kernel each in the other's default space, so that the N/k bound
  // (kernel over N images against knn:k) is read in one working space.
  // flow (last): its fields estimated at start-up from these images (moving sinusoids: most
  // tiles move, so most pixels take the moved path, not delaunay's blend).
  static const char* kMethods[] = {"nearest", "knn:4",         "delaunay",      "nearfield",
                                   "kernel",  "knn:4@display", "kernel@linear", "flow"};
  const char* method = kMethods[state.range(0)];
  RelightOptions o;
  o.method = *parse_method(method);
  o.ambient_t = 0.25;
  auto r = Relighter::create(*fp.package, o);
  VirtualLight l;
  l.position = {0.03, -0.05, 0.6};
  l.direction = glm::dvec3(0.0, 0.0, 1.8) - l.position;
  l.cone_half_angle_deg = 30.0;
  Image out;
  (void)r->render(l, &out);  // loads the images
  for (auto _ : state) {
    l.position.x += 1e-6;
    auto info = r->render(l, &out);
    benchmark::DoNotOptimize(out.pixels.data());
  }
  state.SetLabel(std::string(method) + ", 1920x1080, cone, t=0.25");
}
BENCHMARK(BM_RenderMethod)->DenseRange(0, 7)->UseRealTime()->Unit(benchmark::kMillisecond);

// depth-shadows on the same frame, with a depth map (a block on the ground), against delaunay on
// the same package: each frame marches the query's visibility on a 480 x 270 lattice (the
// captured lights' are made once, on first use).
void BM_RenderDepthShadows(benchmark::State& state) {
  static FramePackage fp(true);
  const char* method = state.range(0) ? "depth-shadows" : "delaunay";
  RelightOptions o;
  o.method = *parse_method(method);
  o.ambient_t = 0.25;
  auto r = Relighter::create(*fp.package, o);
  if (!r) return state.SkipWithError(r.message().c_str());
  VirtualLight l;
  l.position = {0.03, -0.05, 0.6};
  l.direction = glm::dvec3(0.0, 0.0, 1.8) - l.position;
  l.cone_half_angle_deg = 30.0;
  Image out;
  (void)r->render(l, &out);  // loads the images, makes their visibility
  for (auto _ : state) {
    l.position.x += 1e-6;
    auto info = r->render(l, &out);
    benchmark::DoNotOptimize(out.pixels.data());
  }
  state.SetLabel(std::string(method) + ", 1920x1080, cone, t=0.25");
}
BENCHMARK(BM_RenderDepthShadows)->Arg(0)->Arg(1)->UseRealTime()->Unit(benchmark::kMillisecond);

// A directional package of `n` lights on the upper hemisphere (a spiral), w x h, smooth images
// that differ per light: the light-space benchmarks' input.
struct DomePackage {
  std::filesystem::path dir;
  std::unique_ptr<Package> package;
  DomePackage(int n, int w, int h, const char* tag) {
    dir = std::filesystem::temp_directory_path() /
          ("vlight-bench-" + std::string(tag) + "-" + std::to_string(::getpid()));
    Manifest m;
    m.camera = Camera::from_fov(w, h, 20.0);
    m.domain.kind = DomainKind::kDirectional;
    for (int i = 0; i < n; ++i) {
      const double z = 0.1 + 0.9 * (i + 0.5) / n, r = std::sqrt(1 - z * z), a = 2.39996 * i;
      LightSample s;
      s.direction = {r * std::cos(a), r * std::sin(a), -z};
      m.lights.push_back(s);
    }
    auto wr = PackageWriter::begin(dir, m);
    for (int i = 0; i < n; ++i) {
      const glm::dvec3 d = m.lights[size_t(i)].direction;
      Image img(w, h, 3);
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          // A bumpy Lambertian surface: its normal varies over the image.
          const glm::dvec3 nrm =
              glm::normalize(glm::dvec3(0.4 * std::sin(0.05 * x), 0.4 * std::cos(0.043 * y), -1.0));
          const float v = float(std::max(0.0, glm::dot(nrm, d)));
          for (int c = 0; c < 3; ++c) img.at(x, y, c) = v * (0.5f + 0.15f * c);
        }
      (void)wr->add_image(i, img);
    }
    (void)wr->commit();
    package = std::make_unique<Package>(std::move(*Package::open(dir)));
  }
  ~DomePackage() { std::filesystem::remove_all(dir); }
};

// Light-space frames at 1920x1080 from 36 lights: kernel:24 in display space (25 planes) against
// the whole-image blends it competes with.
void BM_RenderLightSpace(benchmark::State& state) {
  static DomePackage dp(36, kWidth, kHeight, "dome36");
  static const char* kMethods[] = {"kernel:24",        "kernel:12", "kernel",
                                   "delaunay@display", "knn:4",     "kernel:24@linear"};
  const char* method = kMethods[state.range(0)];
  RelightOptions o;
  o.method = *parse_method(method);
  o.ambient_t = 0.25;
  auto r = Relighter::create(*dp.package, o);
  if (!r) {
    state.SkipWithError(r.message().c_str());
    return;
  }
  VirtualLight l;
  l.position = glm::dvec3(0.0, 0.0, 1.8) + glm::normalize(glm::dvec3(0.3, 0.2, -0.9));
  l.direction = glm::dvec3(0.0, 0.0, 1.8) - l.position;
  Image out;
  (void)r->render(l, &out);
  for (auto _ : state) {
    l.position.x += 1e-6;
    auto info = r->render(l, &out);
    benchmark::DoNotOptimize(out.pixels.data());
  }
  state.SetLabel(std::string(method) + ", 1920x1080, 36 lights, t=0.25");
}
BENCHMARK(BM_RenderLightSpace)->DenseRange(0, 5)->UseRealTime()->Unit(benchmark::kMillisecond);

// Building kernel:K for 72 images of 402x395 (rti-icon's size): the images are loaded once
// before timing; what is timed is the Gram matrix, the kernel's leave-one-out width search, the
// eigenvectors and the planes.
void BM_BuildLightSpace(benchmark::State& state) {
  static DomePackage dp(72, 402, 395, "dome72");
  const int k = int(state.range(0));
  RelightOptions o;
  o.method = *parse_method(k == 0 ? "kernel" : "kernel:" + std::to_string(k));
  for (int i = 0; i < dp.package->size(); ++i) (void)dp.package->image(i);
  for (auto _ : state) {
    auto r = Relighter::create(*dp.package, o);
    if (!r) {
      state.SkipWithError(r.message().c_str());
      return;
    }
    benchmark::DoNotOptimize(r->bytes_held());
  }
  state.SetLabel(o.method.name() + ", display, 72 images of 402x395");
}
BENCHMARK(BM_BuildLightSpace)->Arg(24)->Arg(0)->UseRealTime()->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK(BM_StreamReadBound)
    ->Arg(1)
    ->Arg(2)
    ->Arg(4)
    ->Arg(8)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_StreamReadWriteBound)
    ->Arg(1)
    ->Arg(2)
    ->Arg(4)
    ->Arg(8)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);
BENCHMARK(BM_Blend)->Arg(1)->Arg(2)->Arg(4)->Arg(8)->UseRealTime()->Unit(benchmark::kMillisecond);
BENCHMARK(BM_RenderFrame)
    ->Args({1, 0})
    ->Args({4, 0})
    ->Args({4, 1})
    ->Args({8, 1})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

// flow against delaunay at 1920x1080 where every pixel moves (issue 13: flow <= 3x delaunay):
// 9 lights whose images are hard stripes, 5 % and 100 % bright, shifted 3 pixels from light to
// light, so that every tile of every field moves and no pixel takes delaunay's blend. The
// fields are estimated at start-up (not timed). range(0): 0 delaunay, 1 flow.
struct StripesPackage {
  std::filesystem::path dir;
  std::unique_ptr<Package> package;
  StripesPackage() {
    dir = std::filesystem::temp_directory_path() /
          ("vlight-bench-stripes-" + std::to_string(::getpid()));
    Manifest m;
    m.camera = Camera::from_fov(kWidth, kHeight, 20.0);
    for (int y = 0; y < 3; ++y)
      for (int x = 0; x < 3; ++x) {
        LightSample s;
        s.position = {(x - 1) * 0.2, (y - 1) * 0.2, 0.0};
        m.lights.push_back(s);
      }
    auto w = PackageWriter::begin(dir, m);
    for (int i = 0; i < 9; ++i) {
      Image img(kWidth, kHeight, 3);
      for (int y = 0; y < kHeight; ++y)
        for (int x = 0; x < kWidth; ++x)
          for (int c = 0; c < 3; ++c)
            img.at(x, y, c) =
                std::sin(0.05f * float(x + 3 * i) + 0.03f * float(y)) > 0 ? 1.0f : 0.05f;
      (void)w->add_image(i, img);
    }
    (void)w->commit();
    package = std::make_unique<Package>(std::move(*Package::open(dir)));
  }
  ~StripesPackage() { std::filesystem::remove_all(dir); }
};

void BM_RenderFlow(benchmark::State& state) {
  static StripesPackage sp;
  RelightOptions o;
  o.method = *parse_method(state.range(0) ? "flow" : "delaunay");
  o.ambient_t = 0.25;
  auto r = Relighter::create(*sp.package, o);
  VirtualLight l;
  l.position = {0.07, -0.05, 0.0};  // inside a triangle: three images, three fields
  l.direction = {0.0, 0.0, 1.0};
  Image out;
  (void)r->render(l, &out);
  for (auto _ : state) {
    l.position.x += 1e-6;
    auto info = r->render(l, &out);
    benchmark::DoNotOptimize(out.pixels.data());
  }
  state.SetLabel(std::string(state.range(0) ? "flow" : "delaunay") +
                 ", 1920x1080, every pixel moving, t=0.25");
}
BENCHMARK(BM_RenderFlow)->Arg(0)->Arg(1)->UseRealTime()->Unit(benchmark::kMillisecond);

// The neural method's decoder per frame (issue 18: teacher <= 150 ms at 320x320, <= 3 s at
// 1920x1080; student <= 25 ms and <= 0.5 s, on 2 cores): vlight's default network, 9 codes and
// 16 cubic light terms, the teacher 25-50-50-50-3 (range(2) = 0) or the student 25-32-32-32-3
// (range(2) = 1); random weights, through FittedModel::evaluate (decoder, sRGB decode, TBB).
// VLIGHT_BENCH_NEURAL_MODEL=M.exr times a trained model file instead: trained models measured
// here decode about twice as fast as these random weights (README "neural").
void BM_NeuralDecode(benchmark::State& state) {
  const int w = int(state.range(0)), h = int(state.range(1));
  const bool student = state.range(2) == 1;
  FittedModel m;
  m.spec = *parse_model_spec(student ? "neural-student" : "neural");
  m.space = FitSpace::kDisplay;
  m.width = w;
  m.height = h;
  NeuralNet& n = m.neural;
  n.code_size = 9;
  n.light_input = NeuralLightInput::kCubic;
  n.code_scale.assign(9, 0.01f);
  n.code_bias.assign(9, -1.0f);
  std::mt19937 rng(1);
  n.codes.resize(size_t(w) * h * 9);
  for (uint8_t& c : n.codes) c = uint8_t(rng() & 0xff);
  std::normal_distribution<float> g(0.0f, 0.15f);
  auto layers = [&](std::vector<int> widths) {
    std::vector<NeuralLayer> out;
    for (size_t i = 0; i + 1 < widths.size(); ++i) {
      NeuralLayer l;
      l.in = widths[i];
      l.out = widths[i + 1];
      for (int e = 0; e < l.in * l.out; ++e) l.weights.push_back(g(rng));
      l.bias.assign(size_t(l.out), 0.05f);
      out.push_back(l);
    }
    return out;
  };
  n.decoder = layers({25, 50, 50, 50, 3});
  n.student = layers({25, 32, 32, 32, 3});
  if (const char* f = std::getenv("VLIGHT_BENCH_NEURAL_MODEL")) {  // a trained model instead
    auto trained = read_model_exr(f);
    if (trained) m = std::move(*trained);
    if (student) (void)use_student(&m);
  }
  Image out;
  glm::dvec3 dir(0.3, -0.2, 0.93);
  for (auto _ : state) {
    dir.x += 1e-6;
    m.evaluate(dir, glm::dvec3(1.0), &out);
    benchmark::DoNotOptimize(out.pixels.data());
  }
  state.SetLabel(std::to_string(w) + "x" + std::to_string(h) + ", 9 codes, " +
                 (student ? "student 25-32-32-32-3" : "teacher 25-50-50-50-3"));
}
BENCHMARK(BM_NeuralDecode)
    ->Args({320, 320, 0})
    ->Args({320, 320, 1})
    ->Args({1920, 1080, 0})
    ->Args({1920, 1080, 1})
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond);

BENCHMARK_MAIN();
