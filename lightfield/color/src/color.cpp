#include "vlight/lightfield/color.h"

#include <OpenColorIO/OpenColorIO.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <cstdlib>

namespace OCIO = OCIO_NAMESPACE;

namespace vlight::lightfield {

struct ColorToLinear::Impl {
  OCIO::ConstCPUProcessorRcPtr cpu;  // null: identity
  std::string description;
};

ColorToLinear::ColorToLinear(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ColorToLinear::ColorToLinear(ColorToLinear&&) noexcept = default;
ColorToLinear& ColorToLinear::operator=(ColorToLinear&&) noexcept = default;
ColorToLinear::~ColorToLinear() = default;

Expected<ColorToLinear> ColorToLinear::create(const std::string& space,
                                              const std::filesystem::path& config_file) {
  auto impl = std::make_unique<Impl>();
  if (space == "linear") {
    impl->description = "linear (no conversion)";
    return ColorToLinear(std::move(impl));
  }
  try {
    OCIO::ConstProcessorRcPtr proc;
    if (space == "srgb") {
      auto srgb = OCIO::ExponentWithLinearTransform::Create();  // sRGB decoding (IEC 61966-2-1)
      srgb->setGamma({2.4, 2.4, 2.4, 1.0});
      srgb->setOffset({0.055, 0.055, 0.055, 0.0});
      srgb->setDirection(OCIO::TRANSFORM_DIR_FORWARD);
      proc = OCIO::Config::CreateRaw()->getProcessor(srgb);
      impl->description = "sRGB -> linear (built in)";
    } else {
      const char* env = std::getenv("OCIO");
      if (config_file.empty() && !(env && *env))
        return Error{"colour space '" + space +
                     "': not built in (srgb, linear); name an OCIO config with --ocio or $OCIO"};
      OCIO::ConstConfigRcPtr config = config_file.empty()
                                          ? OCIO::Config::CreateFromEnv()
                                          : OCIO::Config::CreateFromFile(config_file.c_str());
      if (!config->getColorSpace(space.c_str()))
        return Error{(config_file.empty() ? std::string(env) : config_file.string()) +
                     ": no colour space '" + space + "'"};
      proc = config->getProcessor(space.c_str(), OCIO::ROLE_SCENE_LINEAR);
      impl->description = space + " -> scene_linear (" +
                          (config_file.empty() ? std::string(env) : config_file.string()) + ")";
    }
    impl->cpu = proc->getOptimizedCPUProcessor(OCIO::OPTIMIZATION_DEFAULT);
  } catch (const OCIO::Exception& e) {
    return Error{(config_file.empty() ? std::string("OCIO") : config_file.string()) + ": " +
                 e.what()};
  }
  return ColorToLinear(std::move(impl));
}

std::string ColorToLinear::description() const { return impl_->description; }

void ColorToLinear::apply(Image& img) const {
  if (impl_->cpu && img.channels >= 3) {
    const int rows = std::max(1, (1 << 16) / std::max(1, img.width * img.channels));
    tbb::parallel_for(tbb::blocked_range<int>(0, img.height, rows), [&](auto r) {
      OCIO::PackedImageDesc desc(img.row(r.begin()), img.width, r.end() - r.begin(), img.channels);
      impl_->cpu->apply(desc);
    });
  }
  for (float& v : img.pixels)
    if (!std::isfinite(v)) v = 0.0f;
}

}  // namespace vlight::lightfield
