#include "frame_producer.h"
#include "knn.h"

namespace vlight::lightfield::methods {
namespace {

// Shepard's plain inverse-distance weights over the K nearest samples, w_i = 1 / d_i^2: the
// classic blend without knn:K's taper. Exact at samples, but a sample's weight jumps to 0 when
// it leaves the neighbour set, so the frame pops where the set changes; knn:K exists to remove
// that, and this method is kept to measure it (eval's stability "pop").
class ShepardInterpolant final : public Interpolant {
 public:
  ShepardInterpolant(const LightGrid& grid, int k) : grid_(grid), k_(std::clamp(k, 1, kMaxK)) {}
  std::string name() const override { return "shepard:" + std::to_string(k_); }
  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    int idx[kMaxK];
    double dist[kMaxK];
    const int n = grid_.knn(q.index_point, k_, idx, dist);
    if (const int hit = exact_hit(idx, dist, n); hit >= 0) {
      out->add(hit, 1.0);
      return;
    }
    for (int i = 0; i < n; ++i) out->add(idx[i], 1.0 / (dist[i] * dist[i]));
    out->normalize();
  }

 private:
  const LightGrid& grid_;
  int k_;
};

std::unique_ptr<Interpolant> make(const LightGrid& grid, int k) {
  return std::make_unique<ShepardInterpolant>(grid, k);
}

}  // namespace

extern constinit const MethodEntry kShepard{
    .name = "shepard",
    .parameter = "K",
    .default_parameter = 4,
    .min_parameter = 1,
    .max_parameter = kMaxK,
    .description =
        "the K nearest images, plain inverse-square-distance weights (pops where the set changes)",
    .traits = {.exact_at_samples = true, .continuous = false},
    .make = make_weighted<make>,
    .make_interpolant = make,
};

}  // namespace vlight::lightfield::methods
