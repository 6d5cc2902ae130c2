#include <cmath>
#include <vector>

#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

// Normalised Gaussian weights over the nearest samples, w_i = exp(-d_i^2 / (2 s^2)) / sum, with
// the width s adapted to the local light spacing: kRbfWidth times the spacing of the nearby
// samples (each sample's distance to its nearest neighbour), averaged with inverse-distance
// weights so that s varies smoothly. Smooth in the light's position; not exact at samples.
class RbfInterpolant final : public Interpolant {
 public:
  static constexpr int kNeighbours = 16;
  static constexpr double kRbfWidth = 0.35;
  explicit RbfInterpolant(const LightGrid& grid) : grid_(grid), spacing_(size_t(grid.size()), 1.0) {
    for (int i = 0; i < grid.size(); ++i) {
      int idx[2];
      double dist[2];
      const int n = grid.knn(grid.index_coord(i), 2, idx, dist);
      double d = 0;
      for (int j = 0; j < n; ++j)
        if (idx[j] != i) d = dist[j];
      spacing_[i] = d > 1e-12 ? d : 0.0;  // 0: a single sample, or duplicates only
    }
    double mean = 0;
    int count = 0;
    for (double d : spacing_)
      if (d > 0) mean += d, ++count;
    mean = count ? mean / count : 1.0;
    for (double& d : spacing_)
      if (!(d > 0)) d = mean;  // duplicates take the typical spacing
  }
  std::string name() const override { return "rbf"; }
  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    int idx[kNeighbours];
    double dist[kNeighbours];
    const int n = grid_.knn(q.index_point, kNeighbours, idx, dist);
    double sw = 0, ss = 0;
    for (int i = 0; i < n; ++i) {
      const double w = 1.0 / (dist[i] * dist[i] + 1e-12);
      sw += w;
      ss += w * spacing_[idx[i]];
    }
    const double s = kRbfWidth * ss / sw;
    const double inv = 1.0 / (2 * s * s);
    for (int i = 0; i < n; ++i) {
      const double w = std::exp(-dist[i] * dist[i] * inv);
      if (w > 1e-6) out->add(idx[i], w);
    }
    if (out->count == 0) out->add(idx[0], 1.0);  // far outside: the nearest
    out->normalize();
  }

 private:
  const LightGrid& grid_;
  std::vector<double> spacing_;
};

std::unique_ptr<Interpolant> make(const LightGrid& grid, int) {
  return std::make_unique<RbfInterpolant>(grid);
}

}  // namespace

extern constinit const MethodEntry kRbf{
    .name = "rbf",
    .description =
        "normalised Gaussian weights, width adapted to the local light spacing (smooth, not exact)",
    .traits = {.exact_at_samples = false, .continuous = true},
    .make = make_weighted<make>,
    .make_interpolant = make,
};

}  // namespace vlight::lightfield::methods
