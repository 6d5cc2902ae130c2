#include "vlight/lightfield/interpolants.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <map>

#include "lightfield_fixtures.h"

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

// The method matrix, from the registry: every weighted method (one set of weights per frame)
// at its default parameter and, for one with a parameter, at its smallest and at 8.
std::vector<std::string> weighted_methods(bool exact_only) {
  std::vector<std::string> names;
  for (const MethodEntry* e : method_registry()) {
    if (!e->make_interpolant || (exact_only && !e->traits.exact_at_samples)) continue;
    const std::string n(e->name);
    if (e->parameter.empty()) {
      names.push_back(n);
      continue;
    }
    for (int p : {e->min_parameter, e->default_parameter, std::min(8, e->max_parameter)})
      names.push_back(n + ":" + std::to_string(p));
  }
  return names;
}
// The exact weighted methods, and kernel: its interpolant on its own has lambda = 0 and is exact
// (the method's fitted lambda may not be), with signed weights.
const std::vector<std::string> kMethods = [] {
  std::vector<std::string> m = weighted_methods(true);
  m.push_back("kernel");
  return m;
}();

TEST(Interpolants, ParseMethodNames) {
  EXPECT_EQ(parse_method("nearest")->name(), "nearest");
  EXPECT_EQ(parse_method("knn")->name(), "knn:4");
  EXPECT_EQ(parse_method("knn:7")->name(), "knn:7");
  EXPECT_EQ(parse_method("delaunay")->name(), "delaunay");
  for (const char* bad :
       {"knn:0", "knn:65", "knn:x", "knn:", "rbf?", "", "knn:3.5", "delaunay:2", "hsh:5"})
    EXPECT_FALSE(parse_method(bad).ok()) << bad;
}

// Every entry of the registry: its names parse back to it, its help line and the default lists
// show it, and the matrix above covers every weighted method.
TEST(MethodRegistry, EveryEntryIsReachableByName) {
  const std::string help = methods_help(), list = method_name_list();
  const auto defaults = default_method_names();
  for (const MethodEntry* e : method_registry()) {
    const std::string n(e->name);
    auto spec = parse_method(n);
    ASSERT_TRUE(spec.ok()) << n;
    EXPECT_EQ(spec->entry, e);
    EXPECT_EQ(spec->parameter, e->default_parameter);
    EXPECT_EQ(parse_method(spec->name())->name(), spec->name());
    EXPECT_NE(help.find(n), std::string::npos) << n;
    EXPECT_NE(list.find(n), std::string::npos) << n;
    EXPECT_FALSE(e->description.empty()) << n;
    ASSERT_NE(e->make, nullptr) << n;
    EXPECT_TRUE(e->traits.planar || e->traits.directional) << n;
    EXPECT_EQ(e->traits.fitted, e->traits.bytes_per_pixel != nullptr) << n;
    if (e->in_default_set) {
      EXPECT_NE(std::find(defaults.begin(), defaults.end(), spec->name()), defaults.end()) << n;
    }
    if (!e->parameter.empty()) {
      EXPECT_TRUE(parse_method(n + ":" + std::to_string(e->max_parameter)).ok()) << n;
      EXPECT_FALSE(parse_method(n + ":" + std::to_string(e->max_parameter + 1)).ok()) << n;
    }
  }
  EXPECT_EQ(MethodSpec().name(), kDefaultMethod);
  EXPECT_EQ(help.find("nonexistent"), std::string::npos);
  // Per domain: a method that cannot work there is left out of the default set.
  for (const auto& n : default_method_names(DomainKind::kDirectional))
    EXPECT_TRUE(parse_method(n)->traits().directional) << n;
  const auto all = weighted_methods(false);
  EXPECT_NE(std::find(all.begin(), all.end(), "rbf"), all.end());
  EXPECT_NE(std::find(all.begin(), all.end(), "shepard:4"), all.end());
}

TEST(Interpolants, ExactAtEverySample) {
  LightGrid g = grid_of(naemura_layout());
  for (const std::string& name : kMethods) {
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
  for (const std::string& name : kMethods) {
    auto interp = make_interpolant(g, *parse_method(name));
    const bool signed_weights = parse_method(name)->traits().signed_weights;
    Weights w;
    for (int q = 0; q < 2000; ++q) {
      interp->weights(on_plane(g, u(r), u(r)), &w);
      ASSERT_GE(w.count, 1) << name;
      EXPECT_NEAR(w.sum(), 1.0, 1e-12) << name;
      for (const auto& x : w) {
        if (!signed_weights) {  // a kernel's weights are signed, still summing to 1
          EXPECT_GE(x.weight, 0.0);
          EXPECT_LE(x.weight, 1.0);
        }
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

// The registry's continuity trait, checked for every weighted method at its default parameter
// (knn:1 is nearest, which pops): a continuous method's largest step between neighbouring
// queries is small at a fine step; one that is not continuous jumps, and its jump does not
// shrink with the step.
TEST(MethodRegistry, ContinuityTraitHolds) {
  LightGrid g = grid_of(naemura_layout());
  for (const MethodEntry* e : method_registry()) {
    if (!e->make_interpolant) continue;
    const std::string name(e->name);
    const auto spec = *parse_method(name);
    auto interp = make_interpolant(g, spec);
    ASSERT_TRUE(interp) << name;
    const double coarse = max_jump(g, *interp, 1e-3), fine = max_jump(g, *interp, 1e-4);
    if (spec.traits().continuous) {
      EXPECT_LT(fine, 0.05) << name;
    } else {
      EXPECT_GT(fine, 0.1) << name;
      EXPECT_GT(fine, 0.5 * coarse) << name;
    }
  }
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
  for (const std::string& name : kMethods) {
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
    if (name == "nearest" || name.ends_with(":1")) {
      EXPECT_EQ(m[0], 1.0) << name;
    } else if (name.starts_with("knn") || name.starts_with("shepard") || name == "delaunay") {
      // Fewer samples than K (and delaunay's knn fallback): plain inverse-distance weights,
      // 1/0.05^2 : 1/0.15^2 = 9 : 1.
      EXPECT_NEAR(m[0], 0.9, 1e-12) << name;
      EXPECT_NEAR(m[1], 0.1, 1e-12) << name;
    } else {  // a method added later: the nearer light weighs more
      EXPECT_GT(m[0], m[1]) << name;
    }
  }
}

TEST(Interpolants, DuplicatePositionsAreHarmless) {
  LightGrid g = grid_of({{0, 0, 0}, {0.1, 0, 0}, {0, 0.1, 0}, {0.1, 0, 0}, {0.1, 0.1, 0}});
  for (const std::string& name : kMethods) {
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
  for (const std::string& name : kMethods) {
    Weights w;
    make_interpolant(g, *parse_method(name))->weights(q, &w);
    EXPECT_EQ(w.count, 0) << name;
  }
}

}  // namespace
}  // namespace vlight::test
