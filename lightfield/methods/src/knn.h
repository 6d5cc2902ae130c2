// knn:K's interpolant, also delaunay's fallback on degenerate layouts.
#pragma once

#include <algorithm>

#include "vlight/lightfield/interpolants.h"

namespace vlight::lightfield::methods {

inline constexpr double kExactDistance = 1e-9;  // index-space distance treated as "at the sample"

// Sample index of the lowest-numbered sample at (numerically) zero distance, else -1.
inline int exact_hit(const int* idx, const double* dist, int n) {
  int best = -1;
  for (int i = 0; i < n && dist[i] <= kExactDistance; ++i)
    if (best < 0 || idx[i] < best) best = idx[i];
  return best;
}

// Inverse-distance weights over the K nearest samples (the paper's alpha blend), in Franke and
// Nielson's modified-Shepard form: w_i = ((R - d_i) / (R d_i))^2 with R the distance of the
// (K+1)-th nearest sample, so a sample's weight reaches 0 before it leaves the neighbour set and
// the blend stays continuous as the light moves. Exact at samples.
class KnnInterpolant final : public Interpolant {
 public:
  KnnInterpolant(const LightGrid& grid, int k) : grid_(grid), k_(std::clamp(k, 1, kMaxK)) {}
  std::string name() const override { return "knn:" + std::to_string(k_); }
  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    compute(q.index_point, out);
  }
  void compute(const glm::dvec3& p, Weights* out) const;

 private:
  const LightGrid& grid_;
  int k_;
};

}  // namespace vlight::lightfield::methods
