#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

ModelSpec spec(const MethodContext& c) {
  ModelSpec s;
  s.basis = ModelSpec::Basis::kHsh;
  s.order = c.parameter;
  return s;
}
Expected<std::unique_ptr<FrameProducer>> make(const MethodContext& c) {
  return fitted_model(c, spec(c));
}
Expected<FittedModel> make_model(const MethodContext& c) { return fit_lights_in_use(c, spec(c)); }

int bytes_per_pixel(int order) { return order * order * 3 * 2; }  // N^2 RGB half-float planes

}  // namespace

extern constinit const MethodEntry kHsh{
    .name = "hsh",
    .parameter = "N",
    .default_parameter = 3,
    .min_parameter = 2,
    .max_parameter = 4,
    .description =
        "per-pixel hemispherical harmonics of order N (N^2 terms) fitted to every image (smooth)",
    .traits = {.exact_at_samples = false,
               .continuous = true,
               .fitted = true,
               .per_pixel = true,
               .default_space = FitSpace::kDisplay,  // measured better (README)
               .bytes_per_pixel = bytes_per_pixel},
    .make = make,
    .make_model = make_model,
};

}  // namespace vlight::lightfield::methods
