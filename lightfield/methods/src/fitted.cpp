// The producer shared by the fitted methods (ptm.cpp, hsh.cpp) and the trained ones (neural.cpp).
#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

class Fitted final : public FrameProducer {
 public:
  Fitted(FittedModel model, const LightDomain& domain)
      : model_(std::move(model)), domain_(domain) {}

  Status prepare(const VirtualLight& light, FrameInfo* info) override {
    direction_ = model_direction(info->query);
    intensity_ = light.intensity;
    info->model_direction = direction_;
    return {};
  }
  void fill_rows(int y0, int y1, float* S) const override {
    model_.evaluate_rows(direction_, intensity_, y0, y1, S);
  }
  size_t bytes_held() const override { return model_.bytes(); }
  const FittedModel* model() const override { return &model_; }

 private:
  // From the object centre to the (hull-clamped) query point, as the lights' directions were
  // taken for the fit.
  glm::dvec3 model_direction(const LightQuery& q) const {
    if (domain_.kind == DomainKind::kDirectional) return rig_to_rti_direction(q.index_point);
    const glm::dvec3 p =
        domain_.origin + q.index_point.x * domain_.u_axis + q.index_point.y * domain_.v_axis;
    return rig_to_rti_direction(p - domain_.object_center);
  }

  FittedModel model_;
  LightDomain domain_;
  glm::dvec3 direction_{0.0, 0.0, 1.0}, intensity_{1.0};
};

}  // namespace

Expected<FittedModel> fit_lights_in_use(const MethodContext& c, const ModelSpec& spec) {
  FitOptions fo;
  fo.spec = spec;
  fo.space = c.space;
  fo.progress = c.progress;
  return fit_package_lights(c.package, c.to_package, fo);  // within the cache's budget
}

Expected<std::unique_ptr<FrameProducer>> fitted_model(const MethodContext& c,
                                                      const ModelSpec& spec) {
  auto model = fit_lights_in_use(c, spec);
  if (!model) return model.error();
  return model_producer(c, std::move(*model));
}

std::unique_ptr<FrameProducer> model_producer(const MethodContext& c, FittedModel model) {
  return std::unique_ptr<FrameProducer>(new Fitted(std::move(model), c.grid.domain()));
}

}  // namespace vlight::lightfield::methods
