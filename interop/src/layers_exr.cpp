#include "vlight/interop/layers_exr.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "vlight/lightfield/exr_file.h"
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
  return lightfield::write_exr_channels(file, w, h, names, lightfield::ExrType::kFloat, data.data(),
                                        lightfield::ExrType::kHalf);
}

}  // namespace vlight::interop
