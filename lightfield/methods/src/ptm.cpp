#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

ModelSpec spec(const MethodContext&) {
  ModelSpec s;
  s.basis = ModelSpec::Basis::kPtm;
  return s;
}
Expected<std::unique_ptr<FrameProducer>> make(const MethodContext& c) {
  return fitted_model(c, spec(c));
}
Expected<FittedModel> make_model(const MethodContext& c) { return fit_lights_in_use(c, spec(c)); }

int bytes_per_pixel(int) { return 6 * 3 * 2; }  // six RGB half-float coefficient planes

}  // namespace

extern constinit const MethodEntry kPtm{
    .name = "ptm",
    .description =
        "per-pixel biquadratic polynomial fitted to every image (Malzbender's PTM; smooth, blurs "
        "shadows)",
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
