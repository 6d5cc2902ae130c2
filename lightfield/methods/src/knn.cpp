#include "knn.h"

#include "frame_producer.h"

namespace vlight::lightfield::methods {

void KnnInterpolant::compute(const glm::dvec3& p, Weights* out) const {
  int idx[kMaxK + 1];
  double dist[kMaxK + 1];
  int n = grid_.knn(p, k_ + 1, idx, dist);
  int hit = exact_hit(idx, dist, n);
  if (hit >= 0) {
    out->add(hit, 1.0);
    return;
  }
  const bool tapered = n > k_;
  const int m = std::min(n, k_);
  const double R = tapered ? dist[k_] : 0.0;
  for (int i = 0; i < m; ++i) {
    double w = tapered ? (R - dist[i]) / (R * dist[i]) : 1.0 / dist[i];
    out->add(idx[i], w * w);
  }
  out->normalize();
  if (out->count == 0) {  // all neighbours tied with the (K+1)-th: plain inverse distance
    for (int i = 0; i < m; ++i) out->add(idx[i], 1.0 / (dist[i] * dist[i]));
    out->normalize();
  }
}

namespace {
std::unique_ptr<Interpolant> make(const LightGrid& grid, int k) {
  return std::make_unique<KnnInterpolant>(grid, k);
}
}  // namespace

extern constinit const MethodEntry kKnn{
    .name = "knn",
    .parameter = "K",
    .default_parameter = 4,
    .min_parameter = 1,
    .max_parameter = kMaxK,
    .description =
        "the K nearest images, tapered inverse-distance weights (the paper's alpha blend)",
    .traits = {.exact_at_samples = true, .continuous = true},
    .make = make_weighted<make>,
    .make_interpolant = make,
};

}  // namespace vlight::lightfield::methods
