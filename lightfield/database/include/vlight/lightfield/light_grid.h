// The light-grid database's index (DESIGN.md "LightGrid"): the samples, their index-space
// coordinates and a FLANN exact kd-tree (single tree) over them; plus the 2-D layout used for
// triangulation and the convex hull used to clamp queries.
#pragma once

#include <glm/glm.hpp>
#include <memory>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

// Why a query has the result it has. Every case has a defined result (DESIGN.md "Failure
// cases"): never a crash, never NaN.
enum class QueryStatus {
  kOk,             // the line meets the plane inside the captured hull
  kExtrapolated,   // met outside the hull: clamped to the nearest hull point
  kParallel,       // direction parallel to the plane: P's own projection onto the plane is used
  kPointingAway,   // the beam points away from the object: it lights nothing (ambient only)
  kBehindObject,   // the light is behind the object: captured images cannot light it (ambient only)
  kZeroDirection,  // zero-length direction: no beam (ambient only)
  kInvalidPose,    // NaN or infinite position / direction / cone (ambient only)
};
const char* to_string(QueryStatus status);

struct LightQuery {
  QueryStatus status = QueryStatus::kOk;
  bool lit = true;               // false: the light contributes nothing, ambient only
  glm::dvec3 plane_point{0.0};   // planar: where the line meets the plane (rig frame)
  glm::dvec3 index_point{0.0};   // index space: (u, v, 0) planar, unit vector directional
  glm::dvec2 layout_point{0.0};  // 2-D layout for triangulation (after hull clamping)
};

class LightGrid {
 public:
  // Fails on zero samples, more than kMaxLights, or non-finite coordinates.
  static Expected<LightGrid> build(const LightDomain& domain, std::vector<LightSample> samples);
  LightGrid(LightGrid&&) noexcept;
  LightGrid& operator=(LightGrid&&) noexcept;
  ~LightGrid();

  int size() const;
  int dimension() const;  // 2 planar, 3 directional
  const LightDomain& domain() const;
  const LightSample& sample(int index) const;
  glm::dvec3 index_coord(int index) const;      // (u, v, 0) or unit vector
  glm::dvec2 layout_coord(int index) const;     // plane coords or azimuthal equidistant
  const std::vector<glm::dvec2>& hull() const;  // counter-clockwise, layout space

  // Up to k (<= kMaxK + 1) nearest samples to `index_point` in index space, nearest first
  // (exact search; ties by sample index).
  // Writes indices and Euclidean distances; returns how many (min(k, size())). No allocation.
  int knn(const glm::dvec3& index_point, int k, int* indices, double* distances) const;
  // All samples within `radius` of `index_point`, nearest first.
  std::vector<std::pair<int, double>> radius_search(const glm::dvec3& index_point,
                                                    double radius) const;

  // Mapping between the layout plane and index space.
  glm::dvec2 index_to_layout(const glm::dvec3& index_point) const;
  glm::dvec3 layout_to_index(const glm::dvec2& layout_point) const;

  // Virtual light -> query point (paper Sect. 5.3 "the line through P along D meets Z = 0"),
  // with every failure case resolved and named.
  LightQuery query(const VirtualLight& light) const;

 private:
  struct Impl;
  explicit LightGrid(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vlight::lightfield
