#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "lightfield_fixtures.h"
#include "vlight/lightfield/interpolants.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

LightGrid grid_of(const std::vector<glm::dvec3>& positions) {
  std::vector<LightSample> s(positions.size());
  for (size_t i = 0; i < positions.size(); ++i) s[i].position = positions[i];
  auto g = LightGrid::build(LightDomain{}, s);
  EXPECT_TRUE(g.ok());
  return std::move(*g);
}

// The paper's capture layout: 8x8 at 0.18 m plus 8x8 at 0.09 m.
std::vector<glm::dvec3> naemura_layout() {
  auto p = grid_positions(8, 0.18);
  auto inner = grid_positions(8, 0.09);
  p.insert(p.end(), inner.begin(), inner.end());
  return p;
}

LightQuery on_plane(const LightGrid& g, double x, double y) {
  VirtualLight l;
  l.position = {x, y, 0.5};
  l.direction = {0, 0, 1};
  return g.query(l);
}

std::map<int, double> as_map(const Weights& w) {
  std::map<int, double> m;
  for (const auto& x : w) m[x.sample] += x.weight;
  return m;
}

const char* kMethods[] = {"nearest", "knn:1", "knn:4", "knn:8", "delaunay"};

TEST(Interpolants, ParseMethodNames) {
  EXPECT_EQ(parse_method("nearest")->name(), "nearest");
  EXPECT_EQ(parse_method("knn")->name(), "knn:4");
  EXPECT_EQ(parse_method("knn:7")->name(), "knn:7");
  EXPECT_EQ(parse_method("delaunay")->name(), "delaunay");
  for (const char* bad : {"knn:0", "knn:65", "knn:x", "knn:", "rbf?", "", "knn:3.5"})
    EXPECT_FALSE(parse_method(bad).ok()) << bad;
}

TEST(Interpolants, ExactAtEverySample) {
  LightGrid g = grid_of(naemura_layout());
  for (const char* name : kMethods) {
    auto interp = make_interpolant(g, *parse_method(name));
    Weights w;
    for (int i = 0; i < g.size(); ++i) {
      glm::dvec3 p = g.sample(i).position;
      interp->weights(on_plane(g, p.x, p.y), &w);
      ASSERT_EQ(w.count, 1) << name << " sample " << i;
      EXPECT_EQ(w.items[0].sample, i) << name;
      EXPECT_EQ(w.items[0].weight, 1.0) << name;
    }
  }
}

TEST(Interpolants, WeightsSumToOneAndStayInRange) {
  LightGrid g = grid_of(naemura_layout());
  auto r = rng();
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  for (const char* name : kMethods) {
    auto interp = make_interpolant(g, *parse_method(name));
    Weights w;
    for (int q = 0; q < 2000; ++q) {
      interp->weights(on_plane(g, u(r), u(r)), &w);
      ASSERT_GE(w.count, 1) << name;
      EXPECT_NEAR(w.sum(), 1.0, 1e-12) << name;
      for (const auto& x : w) {
        EXPECT_GE(x.weight, 0.0);
        EXPECT_LE(x.weight, 1.0);
        EXPECT_GE(x.sample, 0);
        EXPECT_LT(x.sample, g.size());
      }
    }
  }
}

TEST(Interpolants, DelaunayIsBarycentricInsideATriangle) {
  LightGrid g = grid_of({{0, 0, 0}, {1, 0, 0}, {0, 1, 0}});
  auto interp = make_interpolant(g, *parse_method("delaunay"));
  Weights w;
  interp->weights(on_plane(g, 0.2, 0.3), &w);
  auto m = as_map(w);
  EXPECT_NEAR(m[0], 0.5, 1e-12);
  EXPECT_NEAR(m[1], 0.2, 1e-12);
  EXPECT_NEAR(m[2], 0.3, 1e-12);
  EXPECT_FALSE(w.fell_back);
}

// Weights as a dense vector over samples, as a function of the query point, must be continuous
// across triangle edges: sample fine steps along many lines; the largest jump between
// neighbouring points shrinks with the step (a jump would stay put).
double max_jump(const LightGrid& g, const Interpolant& interp, double step) {
  auto r = rng();
  std::uniform_real_distribution<double> u(-0.6, 0.6);
  double worst = 0;
  Weights w;
  for (int line = 0; line < 40; ++line) {
    glm::dvec2 a(u(r), u(r)), b(u(r), u(r));
    double len = glm::length(b - a);
    int steps = int(len / step);
    std::vector<double> prev(g.size(), 0.0), cur(g.size());
    for (int s = 0; s <= steps; ++s) {
      glm::dvec2 p = a + (b - a) * (double(s) / std::max(steps, 1));
      interp.weights(on_plane(g, p.x, p.y), &w);
      std::fill(cur.begin(), cur.end(), 0.0);
      for (const auto& x : w) cur[x.sample] += x.weight;
      if (s > 0) {
        double d = 0;
        for (int i = 0; i < g.size(); ++i) d += std::abs(cur[i] - prev[i]);
        worst = std::max(worst, d);
      }
      prev.swap(cur);
    }
  }
  return worst;
}

TEST(Interpolants, DelaunayIsContinuousAcrossTriangleEdges) {
  LightGrid g = grid_of(naemura_layout());
  auto delaunay = make_interpolant(g, *parse_method("delaunay"));
  auto nearest = make_interpolant(g, *parse_method("nearest"));
  double coarse = max_jump(g, *delaunay, 1e-3), fine = max_jump(g, *delaunay, 1e-4);
  // Barycentric weights are Lipschitz: L1 change <= C * step, with C ~ 2 / (triangle height).
  EXPECT_LT(coarse, 0.1);
  EXPECT_LT(fine, 0.01);
  EXPECT_LT(fine, coarse * 0.2);
  // The test can fail: nearest pops by a full weight of 2 at every cell boundary.
  EXPECT_NEAR(max_jump(g, *nearest, 1e-4), 2.0, 1e-9);
}

TEST(Interpolants, KnnIsContinuousToo) {
  LightGrid g = grid_of(naemura_layout());
  auto knn = make_interpolant(g, *parse_method("knn:4"));
  EXPECT_LT(max_jump(g, *knn, 1e-4), 0.05);
}

TEST(Interpolants, CollinearSamplesFallBackToKnn) {
  LightGrid g = grid_of({{0, 0, 0}, {0.1, 0, 0}, {0.2, 0, 0}, {0.3, 0, 0}});
  auto interp = make_interpolant(g, *parse_method("delaunay"));
  Weights w;
  interp->weights(on_plane(g, 0.15, 0.0), &w);
  EXPECT_TRUE(w.fell_back);
  EXPECT_NEAR(w.sum(), 1.0, 1e-12);
  auto m = as_map(w);
  EXPECT_NEAR(m[1], m[2], 1e-12);
  interp->weights(on_plane(g, 0.1, 0.0), &w);
  EXPECT_EQ(w.count, 1);
  EXPECT_EQ(w.items[0].sample, 1);
}

TEST(Interpolants, OneAndTwoSamples) {
  for (const char* name : kMethods) {
    LightGrid one = grid_of({{0.0, 0.0, 0}});
    auto i1 = make_interpolant(one, *parse_method(name));
    Weights w;
    i1->weights(on_plane(one, 0.3, -0.2), &w);
    ASSERT_EQ(w.count, 1) << name;
    EXPECT_EQ(w.items[0].weight, 1.0);
    LightGrid two = grid_of({{0.0, 0.0, 0}, {0.2, 0.0, 0}});
    auto i2 = make_interpolant(two, *parse_method(name));
    i2->weights(on_plane(two, 0.05, 0.0), &w);
    EXPECT_NEAR(w.sum(), 1.0, 1e-12) << name;
    auto m = as_map(w);
    if (std::string(name) == "nearest" || std::string(name) == "knn:1") {
      EXPECT_EQ(m[0], 1.0) << name;
    } else {
      // Fewer samples than K (and delaunay's knn fallback): plain inverse-distance weights,
      // 1/0.05^2 : 1/0.15^2 = 9 : 1.
      EXPECT_NEAR(m[0], 0.9, 1e-12) << name;
      EXPECT_NEAR(m[1], 0.1, 1e-12) << name;
    }
  }
}

TEST(Interpolants, DuplicatePositionsAreHarmless) {
  LightGrid g = grid_of({{0, 0, 0}, {0.1, 0, 0}, {0, 0.1, 0}, {0.1, 0, 0}, {0.1, 0.1, 0}});
  for (const char* name : kMethods) {
    auto interp = make_interpolant(g, *parse_method(name));
    Weights w;
    interp->weights(on_plane(g, 0.1, 0.0), &w);
    ASSERT_EQ(w.count, 1) << name;
    EXPECT_EQ(w.items[0].sample, 1) << name;  // the first of the duplicates
    interp->weights(on_plane(g, 0.04, 0.03), &w);
    EXPECT_NEAR(w.sum(), 1.0, 1e-12) << name;
    for (const auto& x : w) EXPECT_TRUE(std::isfinite(x.weight));
  }
}

TEST(Interpolants, UnlitQueriesGiveNoWeights) {
  LightGrid g = grid_of(naemura_layout());
  VirtualLight l;
  l.position = {0, 0, 1};
  l.direction = {0, 0, -1};
  l.cone_half_angle_deg = 20.0;
  LightQuery q = g.query(l);
  ASSERT_FALSE(q.lit);
  for (const char* name : kMethods) {
    Weights w;
    make_interpolant(g, *parse_method(name))->weights(q, &w);
    EXPECT_EQ(w.count, 0) << name;
  }
}

}  // namespace
}  // namespace vlight::test
