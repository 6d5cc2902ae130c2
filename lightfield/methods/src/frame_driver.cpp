// The one driver of every frame (frame.h): prepare, then bands of rows in parallel, Eq. 1 last.
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cstring>

#include "vlight/lightfield/frame.h"

namespace vlight::lightfield {
namespace {

constexpr int kRows = 8;  // rows per task: a few tens of KiB, stays in cache between passes

void ensure(Image* img, int w, int h, int channels) {
  if (img->width != w || img->height != h || img->channels != channels)
    *img = Image(w, h, channels);
}

}  // namespace

struct FrameDriver::Impl {
  // Per-thread M and K rows (render: the layers are not kept), allocated on a thread's first
  // band and reused.
  tbb::enumerable_thread_specific<std::vector<float>> mask_rows;
};

FrameDriver::FrameDriver() : impl_(std::make_unique<Impl>()) {}
FrameDriver::FrameDriver(FrameDriver&&) noexcept = default;
FrameDriver& FrameDriver::operator=(FrameDriver&&) noexcept = default;
FrameDriver::~FrameDriver() = default;

size_t FrameDriver::bytes_held() const {
  size_t b = 0;
  for (const auto& rows : impl_->mask_rows) b += rows.capacity() * sizeof(float);
  return b;
}

Expected<FrameInfo> FrameDriver::render(FrameProducer& producer, const VirtualLight& light,
                                        double t, Image* out) {
  FrameInfo info;
  if (Status s = producer.prepare(light, &info); !s) return s.error();
  ensure(out, info.layout.width, info.layout.height, 3);
  fill(producer, info.layout, t, out->pixels.data());
  return info;
}

Expected<FrameInfo> FrameDriver::render(FrameProducer& producer, const VirtualLight& light,
                                        double t, std::span<float> I) {
  FrameInfo info;
  if (Status s = producer.prepare(light, &info); !s) return s.error();
  const FrameLayout& L = info.layout;
  if (I.size() != size_t(L.width) * L.height * 3)
    return Error{"render: the output holds " + std::to_string(I.size()) + " floats, a " +
                 std::to_string(L.width) + "x" + std::to_string(L.height) + " RGB frame " +
                 std::to_string(size_t(L.width) * L.height * 3)};
  fill(producer, L, t, I.data());
  return info;
}

// Eq. 1 over the prepared frame, bands of kRows rows in parallel, into `out` (the layout's
// width x height x 3 floats).
void FrameDriver::fill(FrameProducer& producer, const FrameLayout& L, double t_in, float* out) {
  const float t = float(std::clamp(t_in, 0.0, 1.0));
  const size_t row = size_t(L.width) * 3;
  const bool ambient = t > 0 && (L.A_half || L.A);
  tbb::parallel_for(tbb::blocked_range<int>(0, L.height, kRows), [&](auto r) {
    const int y0 = r.begin(), y1 = r.end();
    const size_t n = size_t(y1 - y0) * L.width;
    float* S = out;
    float *M = nullptr, *K = nullptr;
    if (L.M || L.K) {
      auto& rows = impl_->mask_rows.local();
      const size_t need = n * size_t(int(L.M) + int(L.K));
      if (rows.size() < need) rows.resize(need);
      M = L.M ? rows.data() : nullptr;
      K = L.K ? rows.data() + (L.M ? n : 0) : nullptr;
      producer.fill_masks(y0, y1, M, K);
    }
    if (t == 0.0f && !M && !K) return producer.fill_rows(y0, y1, S);  // I = S
    const uint16_t* A_half = ambient && L.A_half ? L.A_half + y0 * row : nullptr;
    const float* A = ambient && !A_half ? L.A + y0 * row : nullptr;
    if (!A && producer.fill_rows_composited(y0, y1, Eq1Layers{M, K, A_half, t}, S)) return;
    producer.fill_rows(y0, y1, S);
    float* I = S + y0 * row;
    if (A)
      composite_span(I, M, K, A, t, n, I);
    else
      composite_span(I, M, K, A_half, t, n, I);
  });
}

Expected<FrameInfo> FrameDriver::render_layers(FrameProducer& producer, const VirtualLight& light,
                                               double t_in, FrameLayers* out) {
  FrameInfo info;
  if (Status s = producer.prepare(light, &info); !s) return s.error();
  const FrameLayout& L = info.layout;
  const float t = float(std::clamp(t_in, 0.0, 1.0));
  const int w = L.width, h = L.height;
  ensure(&out->S, w, h, 3);
  ensure(&out->M, w, h, 1);
  ensure(&out->K, w, h, 1);
  ensure(&out->I, w, h, 3);
  // A is converted or copied once per source (an ambient view does not change under its
  // pointer): out->A_source says what out->A holds, whichever driver wrote it.
  const void* A_source = L.A_half ? static_cast<const void*>(L.A_half) : L.A;
  const bool A_fresh = out->A_source != nullptr && out->A_source == A_source && out->A.width == w &&
                       out->A.height == h && out->A.channels == 3;
  ensure(&out->A, w, h, 3);
  const size_t row = size_t(w) * 3;
  tbb::parallel_for(tbb::blocked_range<int>(0, h, kRows), [&](auto r) {
    const int y0 = r.begin(), y1 = r.end();
    const size_t n = size_t(y1 - y0) * w;
    float* M = out->M.pixels.data() + size_t(y0) * w;
    float* K = out->K.pixels.data() + size_t(y0) * w;
    producer.fill_masks(y0, y1, L.M ? M : nullptr, L.K ? K : nullptr);
    if (!L.M) std::fill(M, M + n, 1.0f);
    if (!L.K) std::fill(K, K + n, 1.0f);
    producer.fill_rows(y0, y1, out->S.pixels.data());
    float* A = out->A.pixels.data() + y0 * row;
    if (!A_fresh) {
      if (L.A_half)
        for (size_t i = 0; i < n * 3; ++i) A[i] = half_to_float(L.A_half[y0 * row + i]);
      else if (L.A)
        std::memcpy(A, L.A + y0 * row, n * 3 * sizeof(float));
      else
        std::fill(A, A + n * 3, 0.0f);
    }
    composite_span(out->S.pixels.data() + y0 * row, M, K, A, t, n, out->I.pixels.data() + y0 * row);
  });
  out->A_source = A_source;
  return info;
}

}  // namespace vlight::lightfield
