// Weighted methods' interpolants: one set of weights over the captured images for a query
// (nearest, knn:K, delaunay, rbf, ...; each in its own file in lightfield/methods/src/, listed in
// the registry, methods.h). The relighter blends the weighted images.
#pragma once

#include <memory>
#include <string>

#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/methods.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

class Interpolant {
 public:
  virtual ~Interpolant() = default;
  virtual std::string name() const = 0;
  // Weights for a query (LightGrid::query). Sums to 1, exact (one sample, weight 1) at a
  // sample for methods whose traits say so. Empty when !query.lit. No allocation.
  virtual void weights(const LightQuery& query, Weights* out) const = 0;
  virtual MethodTuning tuning() const { return {}; }
};

// The grid must outlive the interpolant. Null for methods that do not weight whole images
// (fitted models, nearfield: MethodEntry::make_interpolant is null).
std::unique_ptr<Interpolant> make_interpolant(const LightGrid& grid, const MethodSpec& spec);

}  // namespace vlight::lightfield
