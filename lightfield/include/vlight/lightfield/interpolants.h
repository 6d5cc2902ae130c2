// Selection / interpolation methods (DESIGN.md "Selection and interpolation"): the weighted sums
// of captured images nearest, knn:K and delaunay, and the fitted models ptm and hsh:N
// (reflectance_model.h), which the Relighter evaluates instead of weighting images.
#pragma once

#include <memory>
#include <string>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/reflectance_model.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

struct MethodSpec {
  enum class Kind { kNearest, kKnn, kDelaunay, kRbf, kPtm, kHsh, kNearfield };
  Kind kind = Kind::kKnn;
  int k = 4;                 // knn only; 1..kMaxK
  int order = 3;             // hsh only; 2..4
  std::string name() const;  // the stable name: "nearest", "knn:4", "delaunay", "ptm", "hsh:3"
  bool fitted() const { return kind == Kind::kPtm || kind == Kind::kHsh; }
  ModelSpec model() const;   // fitted methods only
};

// Parses "nearest", "knn", "knn:K" (K in 1..kMaxK), "delaunay", "rbf", "ptm", "hsh", "hsh:N",
// "nearfield" (nearfield.h: per-pixel delaunay weights through a proxy plane).
Expected<MethodSpec> parse_method(const std::string& text);

class Interpolant {
 public:
  virtual ~Interpolant() = default;
  virtual std::string name() const = 0;
  // Weights for a query (LightGrid::query). Sums to 1, exact (one sample, weight 1) at a
  // sample. Empty when !query.lit. No allocation.
  virtual void weights(const LightQuery& query, Weights* out) const = 0;
};

// The grid must outlive the interpolant. Null for fitted methods (they weight no images) and
// for nearfield (its weights differ per pixel).
std::unique_ptr<Interpolant> make_interpolant(const LightGrid& grid, const MethodSpec& spec);

}  // namespace vlight::lightfield
