#include "vlight/interop/layers_exr.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>

#include <algorithm>
#include <cmath>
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
  // Within the half range, never inf or NaN (lightfield::write_exr's rule).
  for (float& v : data) v = std::isnan(v) ? 0.0f : std::clamp(v, -65504.0f, 65504.0f);
  OIIO::ImageSpec spec(w, h, nch, OIIO::TypeDesc::HALF);
  spec.channelnames = names;
  spec.attribute("compression", "zip");
  spec.attribute("DateTime", "");
  // Encoded in memory, written with every write checked (lightfield::write_bytes_atomic).
  std::vector<unsigned char> encoded;
  OIIO::Filesystem::IOVecOutput memory(encoded);
  auto out = OIIO::ImageOutput::create("openexr");
  if (!out || !out->set_ioproxy(&memory) || !out->open(file.string(), spec))
    return make_error(file.string(), "",
                      "cannot be encoded: " + (out ? out->geterror() : OIIO::geterror()));
  bool ok = out->write_image(OIIO::TypeDesc::FLOAT, data.data());
  ok = out->close() && ok;
  if (!ok || encoded.empty())
    return make_error(file.string(), "", "cannot be encoded: " + out->geterror());
  return lightfield::write_bytes_atomic(file, encoded.data(), encoded.size());
}

}  // namespace vlight::interop
