#include "vlight/lightfield/detail/foreign_images.h"

#include "vlight/lightfield/detail/modules.h"

namespace vlight::lightfield::detail {

Expected<const ForeignImageIO*> foreign_image_io() {
  static const Expected<const ForeignImageIO*> io = []() -> Expected<const ForeignImageIO*> {
    auto f = module_function("libvlight-oiio.so", "vlight_foreign_image_io");
    if (!f) return Error{"images other than OpenEXR need OpenImageIO: " + f.message()};
    using Entry = const ForeignImageIO* (*)();
    const ForeignImageIO* io = reinterpret_cast<Entry>(*f)();
    if (!io || io->version != kForeignImageIOVersion)
      return Error{"libvlight-oiio.so is not this build's module (rebuild vlight)"};
    return io;
  }();
  return io;
}

}  // namespace vlight::lightfield::detail
