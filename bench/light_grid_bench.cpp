// LightGrid queries: time per k-nearest query (the Time column, ns) for the paper's 128 lights and
// for 10,000, and the whole selection (virtual light -> query -> weights) per method.
#include <benchmark/benchmark.h>

#include <map>
#include <random>

#include "vlight/lightfield/interpolants.h"
#include "vlight/lightfield/light_grid.h"

namespace {
using namespace vlight::lightfield;

std::vector<LightSample> layout(int n) {
  std::vector<LightSample> s;
  if (n == 128) {  // naemura2002: 8x8 at 0.18 m + 8x8 at 0.09 m
    for (double pitch : {0.18, 0.09})
      for (int y = 0; y < 8; ++y)
        for (int x = 0; x < 8; ++x) {
          LightSample l;
          l.position = {(x - 3.5) * pitch, (y - 3.5) * pitch, 0.0};
          s.push_back(l);
        }
    return s;
  }
  std::mt19937 r(3);
  std::uniform_real_distribution<double> u(-0.63, 0.63);
  for (int i = 0; i < n; ++i) {
    LightSample l;
    l.position = {u(r), u(r), 0.0};
    s.push_back(l);
  }
  return s;
}

const LightGrid& grid(int n) {
  static std::map<int, LightGrid> grids;
  auto it = grids.find(n);
  if (it == grids.end())
    it = grids.emplace(n, std::move(*LightGrid::build(LightDomain{}, layout(n)))).first;
  return it->second;
}

std::vector<glm::dvec3> queries() {
  std::mt19937 r(11);
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  std::vector<glm::dvec3> q(1024);
  for (auto& p : q) p = {u(r), u(r), 0.0};
  return q;
}

void BM_Knn(benchmark::State& state) {
  const LightGrid& g = grid(int(state.range(0)));
  const int k = int(state.range(1));
  auto q = queries();
  int idx[vlight::kMaxK + 1];
  double dist[vlight::kMaxK + 1];
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(g.knn(q[i++ & 1023], k, idx, dist));
  }
}

void BM_Select(benchmark::State& state, const char* method) {
  const LightGrid& g = grid(int(state.range(0)));
  auto interp = make_interpolant(g, *parse_method(method));
  auto q = queries();
  VirtualLight l;
  l.direction = {0.05, -0.02, 1.0};
  Weights w;
  size_t i = 0;
  for (auto _ : state) {
    l.position = q[i++ & 1023] + glm::dvec3(0, 0, 0.6);
    interp->weights(g.query(l), &w);
    benchmark::DoNotOptimize(w.count);
  }
}

void BM_Build(benchmark::State& state) {
  auto s = layout(int(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(LightGrid::build(LightDomain{}, s).ok());
}

}  // namespace

BENCHMARK(BM_Knn)
    ->Args({128, 1})
    ->Args({128, 4})
    ->Args({128, 8})
    ->Args({10000, 1})
    ->Args({10000, 4})
    ->Args({10000, 8});
BENCHMARK_CAPTURE(BM_Select, nearest, "nearest")->Arg(128)->Arg(10000);
BENCHMARK_CAPTURE(BM_Select, knn4, "knn:4")->Arg(128)->Arg(10000);
BENCHMARK_CAPTURE(BM_Select, delaunay, "delaunay")->Arg(128)->Arg(10000);
BENCHMARK(BM_Build)->Arg(128)->Arg(10000)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
