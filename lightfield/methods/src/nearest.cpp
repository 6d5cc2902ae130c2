#include "frame_producer.h"
#include "knn.h"

namespace vlight::lightfield::methods {
namespace {

// The one nearest captured image: the paper's base case. Pops as the light moves.
class NearestInterpolant final : public Interpolant {
 public:
  explicit NearestInterpolant(const LightGrid& grid) : grid_(grid) {}
  std::string name() const override { return "nearest"; }
  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    int idx[2];
    double dist[2];
    int n = grid_.knn(q.index_point, 2, idx, dist);
    int hit = exact_hit(idx, dist, n);
    out->add(hit >= 0 ? hit : idx[0], 1.0);
  }

 private:
  const LightGrid& grid_;
};

std::unique_ptr<Interpolant> make(const LightGrid& grid, int) {
  return std::make_unique<NearestInterpolant>(grid);
}

}  // namespace

extern constinit const MethodEntry kNearest{
    .name = "nearest",
    .description =
        "the one nearest captured image (the paper's base case; pops as the light moves)",
    .traits = {.exact_at_samples = true, .continuous = false},
    .make = make_weighted<make>,
    .make_interpolant = make,
};

}  // namespace vlight::lightfield::methods
