#include "frame_producer.h"

#include <cmath>

namespace vlight::lightfield::methods {

int ImageSource::image_sample(int sample, FrameInfo* info) const {
  if (!stand_ins_ || package_->is_loaded((*to_package_)[sample])) return sample;
  const glm::dvec3 at = grid_->index_coord(sample);
  int best = -1;
  double best_d = 0.0;
  for (int i = 0; i < grid_->size(); ++i) {
    if (!package_->is_loaded((*to_package_)[i])) continue;
    const glm::dvec3 d = grid_->index_coord(i) - at;
    if (best < 0 || glm::dot(d, d) < best_d) best = i, best_d = glm::dot(d, d);
  }
  info->stand_ins.push_back({sample, best});
  return best;
}

Expected<const uint16_t*> ImageSource::pixels(int sample) const {
  auto img = package_->image((*to_package_)[sample]);
  if (!img) return img.error();
  return (*img)->pixels.data();
}

Expected<const HalfImage*> ImageSource::image(int sample) const {
  return package_->image((*to_package_)[sample]);
}

glm::dvec3 ImageSource::scale(int sample, const VirtualLight& light) const {
  const LightSample& s = grid_->sample(sample);
  glm::dvec3 v(0.0);
  for (int c = 0; c < 3; ++c) {
    const double captured = s.intensity[c] * s.exposure;
    const double x = captured > 0 ? light.intensity[c] / captured : 0.0;
    v[c] = std::isfinite(x) ? x : 0.0;
  }
  return v;
}

const Camera& ImageSource::camera() const { return package_->manifest().camera; }

Expected<int> ImageSource::blend_inputs(const Weights& weights, const VirtualLight& light,
                                        FrameInfo* info, BlendInput* inputs, int* samples,
                                        float* shares) const {
  int count = 0;
  for (const Weight& w : weights) {
    const int use = image_sample(w.sample, info);
    if (use < 0) continue;  // nothing loaded yet: this light is left out
    auto px = pixels(use);
    if (!px) return px.error();
    inputs[count].pixels = *px;
    scaled_weights(w.weight, scale(use, light), inputs[count].weight);
    if (samples) samples[count] = use;
    if (shares) shares[count] = float(w.weight);
    ++count;
  }
  return count;
}

namespace {

class WeightedImages final : public FrameProducer {
 public:
  WeightedImages(const MethodContext& c, std::unique_ptr<Interpolant> interpolant)
      : source_(c), interpolant_(std::move(interpolant)) {
    const Camera& cam = source_.camera();
    elements_per_row_ = size_t(cam.width) * 3;
  }

  Status prepare(const VirtualLight& light, FrameInfo* info) override {
    interpolant_->weights(info->query, &info->weights);
    auto count = source_.blend_inputs(info->weights, light, info, inputs_);
    if (!count) return count.error();
    count_ = *count;
    return {};
  }

  void fill_rows(int y0, int y1, float* S) const override {
    blend_span(inputs_, count_, size_t(y0) * elements_per_row_, size_t(y1) * elements_per_row_, S);
  }
  MethodTuning tuning() const override { return interpolant_->tuning(); }
  bool fill_rows_composited(int y0, int y1, const Eq1Layers& eq1, float* I) const override {
    blend_span(inputs_, count_, size_t(y0) * elements_per_row_, size_t(y1) * elements_per_row_, I,
               &eq1);
    return true;
  }

 private:
  ImageSource source_;
  std::unique_ptr<Interpolant> interpolant_;
  size_t elements_per_row_ = 0;
  BlendInput inputs_[kMaxBlendInputs];
  int count_ = 0;
};

}  // namespace

Expected<std::unique_ptr<FrameProducer>> weighted_images(const MethodContext& c,
                                                         std::unique_ptr<Interpolant> interpolant) {
  if (!interpolant) return Error{"internal: a weighted method without an interpolant"};
  if (c.space == FitSpace::kDisplay)
    return light_space_images(c, std::move(interpolant), FitSpace::kDisplay, 0);
  return std::unique_ptr<FrameProducer>(new WeightedImages(c, std::move(interpolant)));
}

}  // namespace vlight::lightfield::methods
