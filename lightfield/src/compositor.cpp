#include "vlight/lightfield/compositor.h"

#include <OpenColorIO/OpenColorIO.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

namespace OCIO = OCIO_NAMESPACE;

namespace vlight::lightfield {

void composite(const Layers& L, double t, float* out) {
  const size_t n = size_t(L.width) * L.height;
  const float ft = float(std::clamp(t, 0.0, 1.0)), s = 1.0f - ft;
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, 1 << 14), [&](auto r) {
    for (size_t p = r.begin(); p < r.end(); ++p) {
      const float m = (L.M ? L.M[p] : 1.0f) * (L.K ? L.K[p] : 1.0f);
      for (int c = 0; c < 3; ++c) {
        float v = s * m * L.S[3 * p + c] + (L.A ? ft * L.A[3 * p + c] : 0.0f);
        out[3 * p + c] = std::isfinite(v) ? v : 0.0f;
      }
    }
  });
}

float shadow_factor(float l, float t1, float t2, float m0) {
  if (!(l >= t1)) return m0;  // also NaN brightness: treated as dark
  if (l >= t2) return 1.0f;
  return m0 + (1.0f - m0) * (l - t1) / (t2 - t1);
}

void shadow_image(const float* brightness, size_t count, float t1, float t2, float m0, float* out) {
  tbb::parallel_for(tbb::blocked_range<size_t>(0, count, 1 << 15), [&](auto r) {
    for (size_t i = r.begin(); i < r.end(); ++i) out[i] = shadow_factor(brightness[i], t1, t2, m0);
  });
}

struct DisplayTransform::Impl {
  OCIO::ConstCPUProcessorRcPtr cpu;
  std::string description;
};

DisplayTransform::DisplayTransform(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
DisplayTransform::DisplayTransform(DisplayTransform&&) noexcept = default;
DisplayTransform& DisplayTransform::operator=(DisplayTransform&&) noexcept = default;
DisplayTransform::~DisplayTransform() = default;

Expected<DisplayTransform> DisplayTransform::create() {
  auto impl = std::make_unique<Impl>();
  const char* env = std::getenv("OCIO");
  try {
    OCIO::ConstProcessorRcPtr proc;
    if (env && *env) {
      OCIO::ConstConfigRcPtr config = OCIO::Config::CreateFromEnv();
      const char* display = config->getDefaultDisplay();
      const char* view = config->getDefaultView(display);
      auto dvt = OCIO::DisplayViewTransform::Create();
      dvt->setSrc(OCIO::ROLE_SCENE_LINEAR);
      dvt->setDisplay(display);
      dvt->setView(view);
      proc = config->getProcessor(dvt);
      impl->description = std::string("OCIO config ") + env + ": scene_linear -> " + display +
                          " / " + view;
    } else {
      // OCIO 2.1 has no built-in configs: a raw config and the sRGB curve built in code
      // (IEC 61966-2-1: gamma 2.4 with a linear segment, offset 0.055), inverted to encode.
      OCIO::ConstConfigRcPtr config = OCIO::Config::CreateRaw();
      auto srgb = OCIO::ExponentWithLinearTransform::Create();
      srgb->setGamma({2.4, 2.4, 2.4, 1.0});
      srgb->setOffset({0.055, 0.055, 0.055, 0.0});
      srgb->setDirection(OCIO::TRANSFORM_DIR_INVERSE);
      proc = config->getProcessor(srgb);
      impl->description = "built-in: linear Rec.709 -> sRGB (OCIO raw config)";
    }
    impl->cpu = proc->getOptimizedCPUProcessor(OCIO::OPTIMIZATION_DEFAULT);
  } catch (const OCIO::Exception& e) {
    return Error{std::string(env && *env ? env : "OCIO") + ": " + e.what()};
  }
  return DisplayTransform(std::move(impl));
}

std::string DisplayTransform::description() const { return impl_->description; }

void DisplayTransform::apply(Image& rgb) const {
  for (float& v : rgb.pixels)
    if (!std::isfinite(v)) v = 0.0f;
  const size_t row_values = size_t(rgb.width) * rgb.channels;
  const int rows_per_task = std::max(1, int((1 << 16) / std::max<size_t>(row_values, 1)));
  tbb::parallel_for(tbb::blocked_range<int>(0, rgb.height, rows_per_task), [&](auto r) {
    OCIO::PackedImageDesc desc(rgb.row(r.begin()), rgb.width, r.end() - r.begin(), rgb.channels);
    impl_->cpu->apply(desc);
  });
  for (float& v : rgb.pixels) v = std::isfinite(v) ? std::clamp(v, 0.0f, 1.0f) : 0.0f;
}

void DisplayTransform::to_srgb8(const Image& linear, std::vector<uint8_t>* out) const {
  Image tmp = linear;
  apply(tmp);
  out->resize(tmp.pixels.size());
  for (size_t i = 0; i < tmp.pixels.size(); ++i)
    (*out)[i] = uint8_t(std::lround(tmp.pixels[i] * 255.0f));
}

}  // namespace vlight::lightfield
