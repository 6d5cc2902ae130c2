// Input colour conversion to scene-linear Rec.709, through OpenColorIO: "srgb" and "linear" are
// built in (OCIO 2.1 ships no configs: a raw config and the sRGB curve built in code); any other
// name is a colour space of the config given (or of $OCIO), converted to its scene_linear role.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"

namespace vlight::lightfield {

class ColorToLinear {
 public:
  // `config`: an OCIO config file; empty = $OCIO when set. Errors name the space or config.
  static Expected<ColorToLinear> create(const std::string& colorspace,
                                        const std::filesystem::path& config = {});
  ColorToLinear(ColorToLinear&&) noexcept;
  ColorToLinear& operator=(ColorToLinear&&) noexcept;
  ~ColorToLinear();

  std::string description() const;
  // In place on RGB (first three channels of each pixel); non-finite results become 0.
  // Thread-safe.
  void apply(Image& image) const;

 private:
  struct Impl;
  explicit ColorToLinear(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vlight::lightfield
