// Private helpers of the methods: the image source every image-reading producer shares (with
// the viewer's stand-ins) and the weighted-images producer that turns an Interpolant into a
// method. Used only by the files in this folder.
#pragma once

#include <array>
#include <cmath>
#include <memory>
#include <vector>

#include "vlight/lightfield/blend.h"
#include "vlight/lightfield/interpolants.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::lightfield::methods {

// Every registry entry (methods.def), for the registry and for methods built on another's.
#define VLIGHT_METHOD(entry) extern const MethodEntry entry;
#include "methods.def"
#undef VLIGHT_METHOD

// The package's images as the grid's samples see them.
class ImageSource {
 public:
  explicit ImageSource(const MethodContext& c)
      : package_(&c.package), grid_(&c.grid), to_package_(&c.to_package), stand_ins_(c.stand_ins) {}

  // The grid sample whose image is used for `sample`: itself, or with stand-ins and its image
  // not loaded, the nearest loaded sample (-1: none yet), recorded in `info`.
  int image_sample(int sample, FrameInfo* info) const;
  // The sample's interleaved RGB binary16 pixels (reads and verifies the image on first use).
  Expected<const uint16_t*> pixels(int sample) const;
  Expected<const HalfImage*> image(int sample) const;  // the same image, with its size
  // The RGB factor that turns sample `sample`'s photograph into `light`'s: the light's
  // intensity over the intensity and exposure it was captured with (0 where not finite).
  glm::dvec3 scale(int sample, const VirtualLight& light) const;
  const Camera& camera() const;
  // The blend inputs of `weights` for `light`: each sample's image (image_sample's, a stand-in
  // recorded in `info`), weighted by its weight x scale (scaled_weights); samples with nothing
  // loaded yet are left out. Per input also the sample used and its weight, where asked.
  // Returns how many inputs were written (at most weights.count).
  Expected<int> blend_inputs(const Weights& weights, const VirtualLight& light, FrameInfo* info,
                             BlendInput* inputs, int* samples = nullptr,
                             float* shares = nullptr) const;

 private:
  const Package* package_;
  const LightGrid* grid_;
  const std::vector<int>* to_package_;
  bool stand_ins_;
};

// A blend input's per-channel weights, weight x scale (ImageSource::scale), finite in float too
// (a tiny exposure can overflow it: the fused Eq. 1 relies on finite weights), else 0.
inline void scaled_weights(double weight, const glm::dvec3& scale, float out[3]) {
  for (int c = 0; c < 3; ++c) {
    const float v = float(weight * scale[c]);
    out[c] = std::isfinite(v) ? v : 0.0f;
  }
}

// A weighted sum of whole captured images (S = sum_i w_i I_i), the weights from `interpolant`;
// in display-referred values (light_space_images, every image read at start-up) when c.space
// says so.
Expected<std::unique_ptr<FrameProducer>> weighted_images(const MethodContext& c,
                                                         std::unique_ptr<Interpolant> interpolant);

// The factory of a weighted method whose interpolant factory is `make` (MethodEntry::make).
template <InterpolantFactory make>
Expected<std::unique_ptr<FrameProducer>> make_weighted(const MethodContext& c) {
  return weighted_images(c, make(c.grid, c.parameter));
}

// A weighted method's images in a working space (light_space.cpp): every grid sample's image
// normalised to unit light as a plane (coefficients empty), or compressed over the light axis
// to the mean and K principal planes (coefficients: (K + 1) x lights, row-major; image i is
// sum_p coefficients[p][i] * plane p), stored as 8-bit codes.
struct LightSpaceModel {
  FitSpace space = FitSpace::kLinear;
  int width = 0, height = 0, lights = 0;
  std::vector<HalfImage> planes;  // half-float planes; empty when stored as codes
  std::vector<float> coefficients;
  // Compressed in display space: the planes as 8-bit codes, value = offset[c] + scale[c] * code
  // per channel (as RTI formats store their coefficients): half the bytes a frame reads. Linear
  // planes stay in `planes` (half floats: HDR ranges would defeat 8 bits).
  std::vector<std::vector<uint8_t>> codes;
  std::vector<std::array<float, 3>> code_scale, code_offset;
  int plane_count() const { return int(codes.empty() ? planes.size() : codes.size()); }
  double build_seconds = 0;
  size_t bytes() const;
};

// Pixels of the Gram matrices (a regular lattice; every pixel of an image up to 512 x 512).
inline constexpr int kGramLatticePixels = 1 << 18;

// G = F F^T (grid samples x samples, row-major) of the samples' working-space images on the
// lattice: the kernel's leave-one-out and the compression's principal planes.
Expected<std::vector<double>> working_gram(const MethodContext& c, FitSpace space);
// The model with `planes` principal planes (0, or at least lights - 1: every image a plane);
// `gram` is working_gram's, computed here when null. `codes` false keeps display-space planes
// as half floats too (a model file's). `query_moment` (samples x samples, row-major), when
// given, is E_Q[w w^T] of the interpolant's weights over its domain's queries: the planes then
// keep the most of the frames over those queries instead of the most of the captured images.
Expected<LightSpaceModel> light_space_model(const MethodContext& c, FitSpace space, int planes,
                                            const std::vector<double>* gram = nullptr,
                                            bool codes = true,
                                            const std::vector<double>* query_moment = nullptr);
// The weighted method of `interpolant`, blended in `space` over light_space_model's planes:
// S = intensity * decode(sum_p beta_p P_p) (display) or intensity * sum_p beta_p P_p (linear),
// beta = coefficients * w. Reads every image at start-up.
Expected<std::unique_ptr<FrameProducer>> light_space_images(
    const MethodContext& c, std::unique_ptr<Interpolant> interpolant, FitSpace space, int planes,
    const std::vector<double>* gram = nullptr, const std::vector<double>* query_moment = nullptr);

// A fitted per-pixel model (reflectance_model.h) of every light in use: the model, and its
// producer (fitted here).
Expected<FittedModel> fit_lights_in_use(const MethodContext& c, const ModelSpec& spec);
Expected<std::unique_ptr<FrameProducer>> fitted_model(const MethodContext& c,
                                                      const ModelSpec& spec);
// The Delaunay triangulation of the grid's layout (delaunay.cpp): sample indices; empty for a
// degenerate layout (fewer than 3 distinct points, or all collinear).
std::vector<std::array<int, 3>> delaunay_triangles(const LightGrid& grid);

// A model already made (a trained neural model read from its file) as the producer.
std::unique_ptr<FrameProducer> model_producer(const MethodContext& c, FittedModel model);

}  // namespace vlight::lightfield::methods
