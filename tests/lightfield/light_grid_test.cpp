#include "vlight/lightfield/light_grid.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "lightfield_fixtures.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

std::vector<LightSample> samples_at(const std::vector<glm::dvec3>& positions) {
  std::vector<LightSample> s(positions.size());
  for (size_t i = 0; i < positions.size(); ++i) s[i].position = positions[i], s[i].id = int(i);
  return s;
}

LightGrid planar_grid(const std::vector<glm::dvec3>& positions) {
  auto g = LightGrid::build(LightDomain{}, samples_at(positions));
  EXPECT_TRUE(g.ok());
  return std::move(*g);
}

VirtualLight light_at(glm::dvec3 p, glm::dvec3 d, std::optional<double> cone = {}) {
  VirtualLight l;
  l.position = p;
  l.direction = d;
  l.cone_half_angle_deg = cone;
  return l;
}

TEST(LightGrid, KnnMatchesBruteForceOn10000Lights) {
  auto r = rng();
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<glm::dvec3> p(10000);
  for (auto& x : p) x = {u(r), u(r), 0.0};
  LightGrid g = planar_grid(p);
  for (int q = 0; q < 200; ++q) {
    glm::dvec3 query(u(r) * 1.2, u(r) * 1.2, 0.0);
    int idx[8];
    double dist[8];
    ASSERT_EQ(g.knn(query, 8, idx, dist), 8);
    std::vector<std::pair<double, int>> all;
    for (int i = 0; i < 10000; ++i) all.push_back({glm::length(p[i] - query), i});
    std::sort(all.begin(), all.end());
    for (int k = 0; k < 8; ++k) {
      EXPECT_EQ(idx[k], all[k].second);
      EXPECT_NEAR(dist[k], all[k].first, 1e-12);
    }
  }
}

TEST(LightGrid, RadiusSearchIsExact) {
  LightGrid g = planar_grid(grid_positions(8, 0.1));
  auto hits = g.radius_search({0.0, 0.0, 0.0}, 0.1);
  // Grid at +-0.05, +-0.15...: the four centre lights are 0.0707 away, the next ring 0.158.
  ASSERT_EQ(hits.size(), 4u);
  for (auto& [i, d] : hits) EXPECT_NEAR(d, std::sqrt(2.0) * 0.05, 1e-12);
  EXPECT_TRUE(g.radius_search({5, 5, 0}, 0.1).empty());
  EXPECT_EQ(g.radius_search({0, 0, 0}, 10.0).size(), 64u);
}

TEST(LightGrid, KnnClampsKToTheDatabaseSize) {
  LightGrid g = planar_grid({{0, 0, 0}, {0.1, 0, 0}});
  int idx[4];
  double dist[4];
  EXPECT_EQ(g.knn({0.09, 0, 0}, 4, idx, dist), 2);
  EXPECT_EQ(idx[0], 1);
}

TEST(LightGrid, DirectionalIndexSpaceIsTheUnitVector) {
  std::vector<LightSample> s(3);
  s[0].direction = {0, 0, -1};
  s[1].direction = glm::normalize(glm::dvec3(1, 0, -1));
  s[2].direction = glm::normalize(glm::dvec3(0, 1, -1));
  LightDomain d;
  d.kind = DomainKind::kDirectional;
  d.object_center = {0, 0, 0};
  auto g = LightGrid::build(d, s);
  ASSERT_TRUE(g.ok());
  EXPECT_EQ(g->dimension(), 3);
  // --pos gives the light's direction from the object: (1, 0, -1) selects sample 1.
  LightQuery q = g->query(light_at({2, 0, -2}, {-1, 0, 1}));
  EXPECT_EQ(q.status, QueryStatus::kOk);
  int idx[1];
  double dist[1];
  g->knn(q.index_point, 1, idx, dist);
  EXPECT_EQ(idx[0], 1);
  EXPECT_NEAR(dist[0], 0.0, 1e-9);
  // Azimuthal equidistant layout round-trips.
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(glm::length(g->layout_to_index(g->layout_coord(i)) - s[i].direction), 0, 1e-12);
  // The far hemisphere is behind the object.
  EXPECT_EQ(g->query(light_at({0, 0, 3}, {0, 0, -1})).status, QueryStatus::kBehindObject);
}

TEST(LightGrid, RefusesBadInput) {
  EXPECT_FALSE(LightGrid::build(LightDomain{}, {}).ok());
  EXPECT_FALSE(LightGrid::build(LightDomain{}, samples_at({{NAN, 0, 0}})).ok());
  // Finite but absurd: float distances would overflow inside the kd-tree.
  EXPECT_FALSE(LightGrid::build(LightDomain{}, samples_at({{0, 0, 0}, {1e20, 0, 0}})).ok());
}

// --- Virtual light -> query: the paper's ray-plane intersection and every failure case. ---

class QueryTest : public ::testing::Test {
 protected:
  LightGrid g_ = planar_grid(grid_positions(5, 0.1));  // x, y in [-0.2, 0.2]
};

TEST_F(QueryTest, LineMeetsThePlane) {
  // From (0.1, 0, 1) pointing at (0, 0, 1.8) - backwards along the line to Z = 0.
  glm::dvec3 P(0.05, 0.0, 1.0), target(0.0, 0.0, 1.8);
  LightQuery q = g_.query(light_at(P, target - P, 20.0));
  EXPECT_EQ(q.status, QueryStatus::kOk);
  EXPECT_TRUE(q.lit);
  EXPECT_NEAR(q.plane_point.x, 0.05 + 0.05 / 0.8, 1e-12);
  EXPECT_NEAR(q.plane_point.z, 0.0, 1e-12);
  LightQuery q2 = g_.query(light_at({0.05, -0.02, 0.9}, {0.0, 0.0, 1.0}));
  EXPECT_EQ(q2.status, QueryStatus::kOk);
  EXPECT_NEAR(q2.index_point.x, 0.05, 1e-12);
  EXPECT_NEAR(q2.index_point.y, -0.02, 1e-12);
  // Exactly on a sample on the plane.
  LightQuery q3 = g_.query(light_at({0.1, 0.1, 0.0}, {0, 0, 1}, 30.0));
  EXPECT_NEAR(glm::length(q3.index_point - glm::dvec3(0.1, 0.1, 0)), 0, 1e-15);
}

TEST_F(QueryTest, OutsideTheHullIsClampedAndReported) {
  LightQuery q = g_.query(light_at({0.1, 0.0, 1.0}, {-0.1, 0.0, 0.8}, 20.0));
  EXPECT_EQ(q.status, QueryStatus::kExtrapolated);
  EXPECT_TRUE(q.lit);
  EXPECT_NEAR(q.index_point.x, 0.2, 1e-12);
  EXPECT_NEAR(q.index_point.y, 0.0, 1e-12);
  // Astronomically far: still the nearest hull point, no overflow.
  LightQuery huge = g_.query(light_at({1e200, 0.05, 0.5}, {0, 0, 1}));
  EXPECT_EQ(huge.status, QueryStatus::kExtrapolated);
  EXPECT_NEAR(huge.index_point.x, 0.2, 1e-12);
  EXPECT_NEAR(huge.index_point.y, 0.05, 1e-6);
  LightQuery far = g_.query(light_at({5, 7, 0.5}, {0, 0, 1}));
  EXPECT_EQ(far.status, QueryStatus::kExtrapolated);
  EXPECT_NEAR(far.index_point.x, 0.2, 1e-12);
  EXPECT_NEAR(far.index_point.y, 0.2, 1e-12);
}

TEST_F(QueryTest, ParallelDirectionUsesTheLightsProjection) {
  LightQuery q = g_.query(light_at({0.05, 0.1, 1.0}, {1, 0, 0}));
  EXPECT_EQ(q.status, QueryStatus::kParallel);
  EXPECT_TRUE(q.lit);
  EXPECT_NEAR(q.index_point.x, 0.05, 1e-12);
  EXPECT_NEAR(q.index_point.y, 0.1, 1e-12);
  // Nearly parallel: the intersection is enormous but finite, then clamped.
  LightQuery n = g_.query(light_at({0, 0, 1.0}, {1, 0, 1e-300}));
  EXPECT_TRUE(std::isfinite(n.index_point.x));
}

TEST_F(QueryTest, PointingAwayLightsNothing) {
  LightQuery q = g_.query(light_at({0, 0, 1.0}, {0, 0, -1}, 20.0));
  EXPECT_EQ(q.status, QueryStatus::kPointingAway);
  EXPECT_FALSE(q.lit);
  // Without a cone the direction only selects the image: still lit.
  LightQuery omni = g_.query(light_at({0, 0, 1.0}, {0, 0, -1}));
  EXPECT_EQ(omni.status, QueryStatus::kOk);
  EXPECT_TRUE(omni.lit);
}

TEST_F(QueryTest, LightBehindTheObject) {
  LightQuery q = g_.query(light_at({0, 0, 2.5}, {0, 0, -1}));
  EXPECT_EQ(q.status, QueryStatus::kBehindObject);
  EXPECT_FALSE(q.lit);
}

TEST_F(QueryTest, LightBehindThePlaneStillMeetsIt) {
  LightQuery q = g_.query(light_at({0.1, 0.0, -0.5}, {-0.1, 0.0, 2.3}, 20.0));
  EXPECT_EQ(q.status, QueryStatus::kOk);
  EXPECT_NEAR(q.index_point.x, 0.1 - 0.1 * 0.5 / 2.3, 1e-12);
}

TEST_F(QueryTest, ZeroDirectionAndNonFinitePoses) {
  EXPECT_EQ(g_.query(light_at({0, 0, 1}, {0, 0, 0})).status, QueryStatus::kZeroDirection);
  EXPECT_FALSE(g_.query(light_at({0, 0, 1}, {0, 0, 0})).lit);
  for (double bad : {double(NAN), double(INFINITY), -double(INFINITY)}) {
    EXPECT_EQ(g_.query(light_at({bad, 0, 1}, {0, 0, 1})).status, QueryStatus::kInvalidPose);
    EXPECT_EQ(g_.query(light_at({0, 0, 1}, {0, bad, 1})).status, QueryStatus::kInvalidPose);
    EXPECT_EQ(g_.query(light_at({0, 0, 1}, {0, 0, 1}, bad)).status, QueryStatus::kInvalidPose);
  }
  EXPECT_EQ(g_.query(light_at({0, 0, 1}, {0, 0, 1}, -5.0)).status, QueryStatus::kInvalidPose);
  LightQuery q = g_.query(light_at({NAN, 0, 1}, {0, 0, 1}));
  EXPECT_FALSE(q.lit);
  EXPECT_TRUE(std::isfinite(q.index_point.x) && std::isfinite(q.index_point.y));
}

TEST(Query, OneAndTwoSampleDatabases) {
  LightGrid one = planar_grid({{0.1, 0.1, 0}});
  LightQuery q = one.query(light_at({0.5, 0.5, 1}, {0, 0, 1}));
  EXPECT_EQ(q.status, QueryStatus::kExtrapolated);
  EXPECT_NEAR(q.index_point.x, 0.1, 1e-12);
  LightGrid two = planar_grid({{0, 0, 0}, {0.2, 0, 0}});
  LightQuery q2 = two.query(light_at({0.1, 0.3, 1}, {0, 0, 1}));
  EXPECT_EQ(q2.status, QueryStatus::kExtrapolated);
  EXPECT_NEAR(q2.index_point.x, 0.1, 1e-12);  // closest point of the segment
  EXPECT_NEAR(q2.index_point.y, 0.0, 1e-12);
}

}  // namespace
}  // namespace vlight::test
