// Fuzz the RTI model readers (.ptm PTM_1.2 and .rti #HSH1.2): never a crash, a hang or a
// sanitizer report; a model either accepts is display-space, has one RGB plane of its size per
// term, and evaluates to finite values that are not negative.
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <string_view>
#include <vector>

#include "vlight/interop/rti_formats.h"

namespace {

void check(const vlight::lightfield::FittedModel& m) {
  using namespace vlight::lightfield;
  const size_t elements = size_t(m.width) * size_t(m.height) * 3;
  if (m.width <= 0 || m.height <= 0 || m.space != FitSpace::kDisplay ||
      int(m.planes.size()) != m.spec.terms())
    std::abort();
  for (const HalfImage& p : m.planes)
    if (p.width != m.width || p.height != m.height || p.channels != 3 ||
        p.pixels.size() != elements)
      std::abort();
  std::vector<float> out(elements);
  m.evaluate_rows(glm::normalize(glm::dvec3(0.3, -0.2, 0.9)), glm::dvec3(1.0), 0, m.height,
                  out.data());
  for (float v : out)
    if (!std::isfinite(v) || v < 0.0f) std::abort();
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view bytes(reinterpret_cast<const char*>(data), size);
  if (auto ptm = vlight::interop::parse_ptm(bytes, "fuzz"); ptm.ok()) check(*ptm);
  if (auto hsh = vlight::interop::parse_hsh(bytes, "fuzz"); hsh.ok()) check(*hsh);
  return 0;
}
