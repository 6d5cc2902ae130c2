#include "vlight/interop/layers_exr.h"

#include <OpenImageIO/imageio.h>

#include <vector>

#include "vlight/lightfield/file_io.h"

namespace vlight::interop {

Status write_layers_exr(const std::filesystem::path& file, const lightfield::FrameLayers& L) {
  const int w = L.I.width, h = L.I.height;
  struct Layer {
    const char* name;
    const lightfield::Image* image;
  } layers[] = {{"S", &L.S}, {"M", &L.M}, {"K", &L.K}, {"A", &L.A}, {"I", &L.I}};
  std::vector<std::string> names;
  for (const auto& l : layers) {
    if (l.image->width != w || l.image->height != h)
      return make_error(file.string(), l.name, "layer size differs from I");
    if (l.image->channels == 1)
      names.push_back(std::string(l.name) + ".Y");
    else
      for (const char* c : {".R", ".G", ".B"}) names.push_back(l.name + std::string(c));
  }
  const int nch = int(names.size());
  std::vector<float> data(size_t(w) * h * nch);
  for (size_t p = 0; p < size_t(w) * h; ++p) {
    int c = 0;
    for (const auto& l : layers)
      for (int k = 0; k < l.image->channels; ++k)
        data[p * nch + c++] = l.image->pixels[p * l.image->channels + k];
  }
  OIIO::ImageSpec spec(w, h, nch, OIIO::TypeDesc::HALF);
  spec.channelnames = names;
  spec.attribute("compression", "zip");
  spec.attribute("DateTime", "");
  const auto tmp = lightfield::temporary_sibling(file);
  auto out = OIIO::ImageOutput::create("openexr");
  if (!out || !out->open(tmp.string(), spec))
    return make_error(file.string(), "",
                      "cannot be written: " + (out ? out->geterror() : OIIO::geterror()));
  bool ok = out->write_image(OIIO::TypeDesc::FLOAT, data.data());
  ok = out->close() && ok;
  std::error_code ec;
  if (!ok) {
    std::filesystem::remove(tmp, ec);
    return make_error(file.string(), "", "cannot be written: " + out->geterror());
  }
  std::filesystem::rename(tmp, file, ec);
  if (ec) return make_error(file.string(), "", "cannot be renamed into place: " + ec.message());
  return {};
}

}  // namespace vlight::interop
