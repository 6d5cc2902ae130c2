#include "vlight/lightfield/display.h"

#include <OpenColorIO/OpenColorIO.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "vlight/lightfield/detail/cpu_features.h"
#include "vlight/lightfield/frame_sink.h"

namespace OCIO = OCIO_NAMESPACE;

namespace vlight::lightfield {
namespace fs = std::filesystem;

struct DisplayTransform::Impl {
  OCIO::ConstCPUProcessorRcPtr cpu;
  std::string description;
  // Per channel: 8-bit output for every half-float input bit pattern, R then G then B tables
  // (empty when the transform mixes channels). NaN maps to 0, as in apply(); unlike apply(),
  // +infinity saturates (the blend's output is always finite: only overflow would reach it).
  std::vector<uint8_t> table;

  void build_table() {
    constexpr int kHalves = 1 << 16;
    std::vector<float> rgb(size_t(kHalves) * 3);
    for (int h = 0; h < kHalves; ++h) {
      const float v = half_to_float(uint16_t(h));
      // Floats past the half range convert to infinity: they saturate, as apply() clamps them.
      const float x = std::isnan(v) ? 0.0f : std::clamp(v, -65504.0f, 65504.0f);
      rgb[3 * h] = rgb[3 * h + 1] = rgb[3 * h + 2] = x;
    }
    OCIO::PackedImageDesc desc(rgb.data(), kHalves, 1, 3);
    cpu->apply(desc);
    table.resize(size_t(kHalves) * 3);
    for (int c = 0; c < 3; ++c)
      for (int h = 0; h < kHalves; ++h) {
        const float v = rgb[3 * h + c];
        table[size_t(c) * kHalves + h] =
            std::isfinite(v) ? uint8_t(std::lround(std::clamp(v, 0.0f, 1.0f) * 255.0f)) : 0;
      }
  }
};

namespace {

#if VLIGHT_X86_SIMD
// One row of interleaved RGB floats to RGBA8 through the per-channel tables.
__attribute__((target("avx2,f16c"))) void rgba8_row_f16c(const float* in, int width,
                                                         const uint8_t* table, uint8_t* out) {
  const uint8_t* tr = table;
  const uint8_t* tg = table + (1 << 16);
  const uint8_t* tb = table + 2 * (1 << 16);
  alignas(32) uint16_t h[24];
  int x = 0;
  for (; x + 8 <= width; x += 8) {  // 8 pixels = 24 floats = 3 conversions
    for (int j = 0; j < 3; ++j) {
      const __m128i v =
          _mm256_cvtps_ph(_mm256_loadu_ps(in + 3 * x + 8 * j), _MM_FROUND_TO_NEAREST_INT);
      _mm_store_si128(reinterpret_cast<__m128i*>(h + 8 * j), v);
    }
    for (int p = 0; p < 8; ++p) {
      uint8_t* o = out + 4 * (x + p);
      o[0] = tr[h[3 * p]];
      o[1] = tg[h[3 * p + 1]];
      o[2] = tb[h[3 * p + 2]];
      o[3] = 255;
    }
  }
  for (; x < width; ++x) {
    uint8_t* o = out + 4 * x;
    o[0] = tr[float_to_half(in[3 * x])];
    o[1] = tg[float_to_half(in[3 * x + 1])];
    o[2] = tb[float_to_half(in[3 * x + 2])];
    o[3] = 255;
  }
}

#endif

void rgba8_row_portable(const float* in, int width, const uint8_t* table, uint8_t* out) {
  for (int x = 0; x < width; ++x) {
    for (int c = 0; c < 3; ++c)
      out[4 * x + c] = table[size_t(c) << 16 | float_to_half(in[3 * x + c])];
    out[4 * x + 3] = 255;
  }
}

}  // namespace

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
      impl->description =
          std::string("OCIO config ") + env + ": scene_linear -> " + display + " / " + view;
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
    if (!proc->hasChannelCrosstalk()) impl->build_table();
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

bool DisplayTransform::per_channel() const { return !impl_->table.empty(); }

void DisplayTransform::to_rgba8(const Image& linear, uint8_t* out) const {
  const int w = linear.width, h = linear.height;
  if (linear.channels != 3 || w <= 0 || h <= 0) return;
  if (impl_->table.empty()) {  // a transform that mixes channels: OCIO per band of rows
    tbb::parallel_for(tbb::blocked_range<int>(0, h, 16), [&](auto r) {
      Image band(w, r.end() - r.begin(), 3);
      std::copy(linear.row(r.begin()), linear.row(r.begin()) + band.pixels.size(),
                band.pixels.begin());
      apply(band);
      for (size_t p = 0; p < size_t(w) * band.height; ++p) {
        uint8_t* o = out + (size_t(r.begin()) * w + p) * 4;
        for (int c = 0; c < 3; ++c) o[c] = uint8_t(std::lround(band.pixels[3 * p + c] * 255.0f));
        o[3] = 255;
      }
    });
    return;
  }
  const bool f16c = detail::have_avx2_fma_f16c();
  const uint8_t* table = impl_->table.data();
  tbb::parallel_for(tbb::blocked_range<int>(0, h, 8), [&](auto r) {
    for (int y = r.begin(); y < r.end(); ++y) {
      uint8_t* o = out + size_t(y) * w * 4;
#if VLIGHT_X86_SIMD
      if (f16c) {
        rgba8_row_f16c(linear.row(y), w, table, o);
        continue;
      }
#endif
      rgba8_row_portable(linear.row(y), w, table, o);
    }
  });
}

Status write_image(const fs::path& file, const Image& linear) {
  if (has_extension(file, ".exr")) return write_exr(file, linear);
  if (has_extension(file, ".png")) {
    auto display = DisplayTransform::create();
    if (!display) return display.error();
    std::vector<uint8_t> bytes;
    if (linear.channels != 3) return make_error(file.string(), "", "PNG output needs RGB");
    display->to_srgb8(linear, &bytes);
    return write_png8(file, linear.width, linear.height, 3, bytes);
  }
  return make_error(
      file.string(), "",
      "unknown image extension '" + file.extension().string() + "' (use .exr or .png)");
}

}  // namespace vlight::lightfield
