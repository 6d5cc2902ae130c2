// Rays per second of the synthetic capture on the embedded sample scene (320 x 240): one light
// per iteration (shadow rays), and the renderer's construction (BVH build + primary rays).
#include <benchmark/benchmark.h>

#include <cstdio>
#include <cstdlib>

#include "vlight/capture/plan.h"
#include "vlight/capture/synth.h"

namespace {

using vlight::capture::SynthRenderer;

const vlight::capture::CapturePlan& plan() {
  static const auto p = *vlight::capture::preset_plan("naemura2002");
  return p;
}

// Renders the sample scene lit by the naemura2002 lights in turn.
void BM_SynthRender(benchmark::State& state) {
  auto renderer = SynthRenderer::create(vlight::capture::sample_scene());
  if (!renderer) {
    state.SkipWithError(renderer.message().c_str());
    return;
  }
  const uint64_t start = renderer->rays_traced();
  size_t i = 0;
  for (auto _ : state) {
    vlight::lightfield::VirtualLight light;
    light.position = plan().positions[i++ % plan().positions.size()];
    auto image = renderer->render(light);
    benchmark::DoNotOptimize(image.pixels.data());
  }
  const auto& cam = renderer->camera();
  state.counters["rays_per_s"] =
      benchmark::Counter(double(renderer->rays_traced() - start), benchmark::Counter::kIsRate);
  state.counters["pixels_per_s"] = benchmark::Counter(
      double(cam.width) * cam.height * double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SynthRender)->Unit(benchmark::kMillisecond)->UseRealTime();

// Builds the Embree scene and traces the G-buffer's primary rays.
void BM_SynthCreate(benchmark::State& state) {
  const auto scene = vlight::capture::sample_scene();
  uint64_t rays = 0;
  for (auto _ : state) {
    auto renderer = SynthRenderer::create(scene);
    if (!renderer) {
      state.SkipWithError(renderer.message().c_str());
      return;
    }
    rays += renderer->rays_traced();
  }
  state.counters["rays_per_s"] = benchmark::Counter(double(rays), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SynthCreate)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace

BENCHMARK_MAIN();
