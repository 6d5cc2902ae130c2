// vlight eval on the sample dataset (naemura2002 grid, 160x120) against ground truth from the
// sample scene, every method, the default query sets: the whole evaluation's time, and each
// method's ms per frame as the evaluation measures it.
#include <benchmark/benchmark.h>
#include <unistd.h>

#include <filesystem>

#include "vlight/capture/plan.h"
#include "vlight/capture/synth.h"
#include "vlight/eval/evaluate.h"

namespace {
using namespace vlight;

struct SamplePackage {
  std::filesystem::path dir;
  std::unique_ptr<lightfield::Package> package;
  capture::Scene scene = capture::sample_scene(160, 120);
  SamplePackage() {
    dir = std::filesystem::temp_directory_path() /
          ("vlight-eval-bench-" + std::to_string(::getpid()));
    capture::SynthOptions o;
    o.progress = false;
    (void)capture::synth_package(scene, *capture::preset_plan("naemura2002"), dir, o);
    package = std::make_unique<lightfield::Package>(std::move(*lightfield::Package::open(dir)));
  }
  ~SamplePackage() { std::filesystem::remove_all(dir); }
};

void BM_EvalSample(benchmark::State& state) {
  static SamplePackage sp;
  eval::EvalOptions o;
  o.protocol = eval::Protocol::kTruthScene;
  o.truth_scene = sp.scene;
  o.progress = false;
  eval::Report last;
  for (auto _ : state) {
    auto r = eval::evaluate(*sp.package, o);
    if (!r) {
      state.SkipWithError(r.message().c_str());
      return;
    }
    last = std::move(*r);
  }
  for (const auto& m : last.methods) state.counters[m.method + "_ms"] = m.ms_per_frame;
  state.counters["queries"] = double(last.queries.size());
  state.SetLabel("7 methods, " + std::to_string(last.queries.size()) +
                 " queries, 160x120, 2 cores");
}
BENCHMARK(BM_EvalSample)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(2);

}  // namespace

BENCHMARK_MAIN();
