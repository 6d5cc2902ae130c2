// Selection / interpolation methods that are weighted sums of captured images
// (DESIGN.md "Selection and interpolation"): nearest, knn:K, delaunay.
#pragma once

#include <memory>
#include <string>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

struct MethodSpec {
  enum class Kind { kNearest, kKnn, kDelaunay };
  Kind kind = Kind::kKnn;
  int k = 4;                 // knn only; 1..kMaxK
  std::string name() const;  // the stable name: "nearest", "knn:4", "delaunay"
};

// Parses "nearest", "knn", "knn:K" (K in 1..kMaxK), "delaunay".
Expected<MethodSpec> parse_method(const std::string& text);

class Interpolant {
 public:
  virtual ~Interpolant() = default;
  virtual std::string name() const = 0;
  // Weights for a query (LightGrid::query). Sums to 1, exact (one sample, weight 1) at a
  // sample. Empty when !query.lit. No allocation.
  virtual void weights(const LightQuery& query, Weights* out) const = 0;
};

// The grid must outlive the interpolant.
std::unique_ptr<Interpolant> make_interpolant(const LightGrid& grid, const MethodSpec& spec);

}  // namespace vlight::lightfield
