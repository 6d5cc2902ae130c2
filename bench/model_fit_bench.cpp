// Fitted reflectance models (lightfield/reflectance_model.h): the per-pixel least-squares fit of
// ptm, hsh:2 and hsh:3 to 72 half-float RGB images of 1024x1024 (time per megapixel), and the
// per-frame evaluation of a fitted model at 1920x1080 (time per frame; the models fitted to 24
// images), each in the linear and the display fit space. Inputs are synthetic (a matte surface
// of pseudo-random normals and albedo) and deterministic, made once per process.
#include <benchmark/benchmark.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "vlight/lightfield/image.h"
#include "vlight/lightfield/reflectance_model.h"

namespace {
using namespace vlight::lightfield;

constexpr int kFitLights = 72;
constexpr int kFitWidth = 1024, kFitHeight = 1024;
constexpr int kEvalWidth = 1920, kEvalHeight = 1080, kEvalLights = 24;
constexpr double kPi = 3.14159265358979323846;

// splitmix64: a cheap deterministic stream of uniform floats in [0, 1).
struct Random {
  uint64_t state;
  explicit Random(uint64_t seed) : state(seed) {}
  uint64_t next() {
    uint64_t z = (state += 0x9e3779b97f4a7c15ull);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
  }
  float uniform() { return float(next() >> 40) * (1.0f / 16777216.0f); }
};

// `count` directions on a golden-angle spiral, equal-area in z from elevation 20 degrees to the
// zenith (RTI convention: z towards the camera, so z > 0).
std::vector<glm::dvec3> hemisphere_spiral(int count) {
  const double z_min = std::sin(20.0 * kPi / 180.0);
  const double golden = kPi * (3.0 - std::sqrt(5.0));
  std::vector<glm::dvec3> dirs;
  for (int i = 0; i < count; ++i) {
    const double z = z_min + (1.0 - z_min) * (i + 0.5) / count;
    const double r = std::sqrt(std::max(0.0, 1.0 - z * z));
    const double phi = golden * i;
    dirs.push_back({r * std::cos(phi), r * std::sin(phi), z});
  }
  return dirs;
}

// A synthetic matte surface under `dirs`: per pixel a pseudo-random normal (tilted up to about
// 30 degrees) and albedo, value = albedo * (max(0, n.l) + 0.05) plus 1% noise, clamped to
// [0, 1]; deterministic (seeded by `seed`), scene-linear, as half-float RGB images.
std::vector<HalfImage> matte_images(int width, int height, const std::vector<glm::dvec3>& dirs,
                                    uint64_t seed) {
  const size_t pixels = size_t(width) * height;
  std::vector<float> normal(pixels * 3), albedo(pixels * 3);
  Random r(seed);
  for (size_t p = 0; p < pixels; ++p) {
    const glm::vec3 n =
        glm::normalize(glm::vec3(1.2f * r.uniform() - 0.6f, 1.2f * r.uniform() - 0.6f, 1.0f));
    for (int c = 0; c < 3; ++c) {
      normal[p * 3 + c] = n[c];
      albedo[p * 3 + c] = 0.15f + 0.7f * r.uniform();
    }
  }
  std::vector<HalfImage> images;
  images.reserve(dirs.size());
  for (size_t i = 0; i < dirs.size(); ++i) {
    const glm::vec3 l(dirs[i]);
    Random noise(seed * 1000 + i);
    Image img(width, height, 3);
    for (size_t p = 0; p < pixels; ++p) {
      const float shade =
          std::max(0.0f, normal[p * 3] * l.x + normal[p * 3 + 1] * l.y + normal[p * 3 + 2] * l.z) +
          0.05f;
      for (int c = 0; c < 3; ++c) {
        const float v = albedo[p * 3 + c] * shade * (0.99f + 0.02f * noise.uniform());
        img.pixels[p * 3 + c] = std::clamp(v, 0.0f, 1.0f);
      }
    }
    images.push_back(to_half(img));
  }
  return images;
}

struct FitData {
  std::vector<HalfImage> images;
  FitInput input;
  FitData(int width, int height, int lights, uint64_t seed) {
    input.directions_rti = hemisphere_spiral(lights);
    input.scales.assign(lights, glm::dvec3(1.0));
    images = matte_images(width, height, input.directions_rti, seed);
    for (const HalfImage& im : images) input.images.push_back(&im);
  }
};

// The fit's input: 72 lights at 1024x1024.
const FitData& fit_data() {
  static const FitData d(kFitWidth, kFitHeight, kFitLights, 1);
  return d;
}

ModelSpec spec_of(int64_t arg) {
  ModelSpec s;
  if (arg == 0) {
    s.basis = ModelSpec::Basis::kPtm;
  } else {
    s.basis = ModelSpec::Basis::kHsh;
    s.order = int(arg);  // 2 or 3
  }
  return s;
}

FitSpace space_of(int64_t arg) { return arg == 0 ? FitSpace::kLinear : FitSpace::kDisplay; }

void BM_FitModel(benchmark::State& state) {
  const FitData& d = fit_data();
  FitOptions o;
  o.spec = spec_of(state.range(0));
  o.space = space_of(state.range(1));
  const auto t0 = std::chrono::steady_clock::now();
  for (auto _ : state) {
    auto model = fit_model(d.input, o);
    if (!model) {
      state.SkipWithError(model.message().c_str());
      return;
    }
    benchmark::DoNotOptimize(model->planes.data());
    benchmark::ClobberMemory();
  }
  const double ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  const double mpx = double(kFitWidth) * kFitHeight / 1e6;
  // Wall time per megapixel (ms, averaged over the iterations) and megapixels per second.
  state.counters["ms_per_Mpx"] = benchmark::Counter(ms / mpx, benchmark::Counter::kAvgIterations);
  state.counters["Mpx_per_s"] =
      benchmark::Counter(mpx, benchmark::Counter::kIsIterationInvariantRate);
  state.counters["cores"] = double(std::thread::hardware_concurrency());
  // Every input image read once: 72 images x 6 bytes per pixel (RGB half).
  state.SetBytesProcessed(state.iterations() * int64_t(kFitLights) * kFitWidth * kFitHeight * 6);
  state.SetLabel(o.spec.name() + " " + to_string(o.space) + " " + std::to_string(kFitLights) +
                 " lights " + std::to_string(kFitWidth) + "x" + std::to_string(kFitHeight));
}

// The evaluated models: fitted once per basis and space to 24 synthetic 1920x1080 images.
const FittedModel& eval_model(const ModelSpec& spec, FitSpace space) {
  static const FitData data(kEvalWidth, kEvalHeight, kEvalLights, 2);
  static std::map<std::pair<std::string, int>, FittedModel> models;
  const auto key = std::make_pair(spec.name(), int(space));
  auto it = models.find(key);
  if (it == models.end()) {
    FitOptions o;
    o.spec = spec;
    o.space = space;
    auto m = fit_model(data.input, o);
    if (!m) {
      std::fprintf(stderr, "model_fit_bench: %s\n", m.message().c_str());
      std::abort();
    }
    it = models.emplace(key, std::move(*m)).first;
  }
  return it->second;
}

void BM_EvaluateModel(benchmark::State& state) {
  const FittedModel& model = eval_model(spec_of(state.range(0)), space_of(state.range(1)));
  const int t = model.spec.terms();
  Image out;
  glm::dvec3 dir = glm::normalize(glm::dvec3(0.3, -0.2, 0.9));
  const glm::dvec3 intensity(1.0, 0.9, 0.8);
  model.evaluate(dir, intensity, &out);  // allocates the output
  for (auto _ : state) {
    dir.x += 1e-6;  // a moving light
    model.evaluate(dir, intensity, &out);
    benchmark::DoNotOptimize(out.pixels.data());
    benchmark::ClobberMemory();
  }
  const double elements = double(kEvalWidth) * kEvalHeight * 3;
  // Time per frame is the Time column (ms); frames per second and bytes moved per second here.
  state.counters["fps"] =
      benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["GBps"] = benchmark::Counter(
      (double(t) * elements * 2 + elements * 4) * double(state.iterations()) / 1e9,
      benchmark::Counter::kIsRate);
  state.counters["cores"] = double(std::thread::hardware_concurrency());
  state.SetLabel(model.spec.name() + " " + to_string(model.space) + " " +
                 std::to_string(kEvalWidth) + "x" + std::to_string(kEvalHeight));
}

}  // namespace

// Args: basis (0 = ptm, 2 = hsh:2, 3 = hsh:3) x fit space (0 = linear, 1 = display).
BENCHMARK(BM_FitModel)
    ->ArgNames({"basis", "space"})
    ->ArgsProduct({{0, 2, 3}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(BM_EvaluateModel)
    ->ArgNames({"basis", "space"})
    ->ArgsProduct({{0, 2, 3}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

BENCHMARK_MAIN();
