#include "vlight/lightfield/relighter.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "vlight/lightfield/blend.h"
#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/spot.h"

namespace vlight::lightfield {

Status RelightOptions::check() const {
  if (!(ambient_t >= 0.0 && ambient_t <= 1.0)) return Error{"ambient: t must be in [0, 1]"};
  if (!method.entry) return Error{"method: none"};
  const MethodEntry& e = *method.entry;
  if (!e.parameter.empty() &&
      (method.parameter < e.min_parameter || method.parameter > e.max_parameter))
    return Error{"method: " + std::string(e.parameter) + " must be in " +
                 std::to_string(e.min_parameter) + ".." + std::to_string(e.max_parameter)};
  return {};
}

struct Relighter::Impl {
  const Package* package = nullptr;
  RelightOptions options;
  LightGrid grid;
  std::vector<int> to_package;               // grid sample -> package light
  std::unique_ptr<MethodProducer> producer;  // the method's S
  // Per-thread spot-mask rows, allocated on a thread's first frame and reused.
  tbb::enumerable_thread_specific<std::vector<float>> mask_rows;

  explicit Impl(LightGrid g) : grid(std::move(g)) {}

  // The query for `light` and the method's selection (FrameInfo), and the ambient view when t > 0
  // (null: none needed, or with stand-ins not loaded yet).
  Expected<const HalfImage*> prepare(const VirtualLight& light, double t, FrameInfo* info) {
    info->query = grid.query(light);
    if (Status s = producer->prepare(light, info); !s) return s.error();
    if (!(t > 0)) return nullptr;
    if (options.stand_ins && !package->ambient_loaded()) {
      info->ambient_pending = true;
      return nullptr;
    }
    auto a = package->ambient();
    if (!a) return a.error();
    return *a;
  }

  // S rows [y0, y1): the method's, or black when the light lights nothing.
  void fill_rows(const FrameInfo& info, int y0, int y1, float* S) const {
    const size_t row = size_t(package->manifest().camera.width) * 3;
    if (info.query.lit)
      producer->fill_rows(y0, y1, S);
    else
      std::fill(S + y0 * row, S + y1 * row, 0.0f);
  }
};

Relighter::Relighter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Relighter::Relighter(Relighter&&) noexcept = default;
Relighter& Relighter::operator=(Relighter&&) noexcept = default;
Relighter::~Relighter() = default;

Expected<Relighter> Relighter::create(const Package& package, const RelightOptions& options) {
  if (Status s = options.check(); !s) return s.error();
  const Manifest& manifest = package.manifest();
  const auto& all = manifest.lights;
  if (!options.method.supports(manifest.domain.kind))
    return Error{package.path().string() + ": " + options.method.name() + " needs a " +
                 (options.method.traits().planar ? "planar package (lights at positions)"
                                                 : "directional package (light directions)") +
                 "; this one is " + to_string(manifest.domain.kind)};
  std::vector<int> to_package = options.lights;
  if (to_package.empty())
    for (int i = 0; i < int(all.size()); ++i) to_package.push_back(i);
  std::vector<LightSample> samples;
  for (int i : to_package) {
    if (i < 0 || i >= int(all.size()))
      return Error{package.path().string() + ": lights: no light " + std::to_string(i)};
    samples.push_back(all[i]);
  }
  auto grid = LightGrid::build(manifest.domain, samples);
  if (!grid) return Error{package.path().string() + ": " + grid.message()};
  auto impl = std::make_unique<Impl>(std::move(*grid));
  impl->to_package = std::move(to_package);
  impl->package = &package;
  impl->options = options;
  const MethodContext context{.package = package,
                              .grid = impl->grid,
                              .to_package = impl->to_package,
                              .parameter = options.method.parameter,
                              .fit_space = options.fit_space,
                              .progress = options.progress,
                              .nearfield_depth = options.nearfield_depth,
                              .stand_ins = options.stand_ins};
  auto producer = options.method.entry->make(context);
  if (!producer) return producer.error();
  impl->producer = std::move(*producer);
  return Relighter(std::move(impl));
}

const LightGrid& Relighter::grid() const { return impl_->grid; }
const RelightOptions& Relighter::options() const { return impl_->options; }
void Relighter::set_ambient_t(double t) {
  impl_->options.ambient_t = std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 0.0;
}
const FittedModel* Relighter::model() const { return impl_->producer->model(); }
int Relighter::package_index(int grid_index) const { return impl_->to_package[grid_index]; }

size_t Relighter::bytes_held() const {
  const Impl& im = *impl_;
  size_t b = im.to_package.size() * sizeof(int) + im.producer->bytes_held();
  for (const auto& rows : im.mask_rows) b += rows.capacity() * sizeof(float);
  return b;
}

Expected<FrameInfo> Relighter::render(const VirtualLight& light, Image* out) {
  Impl& im = *impl_;
  const Manifest& m = im.package->manifest();
  const Camera& cam = m.camera;
  FrameInfo info;
  const float t = float(im.options.ambient_t);
  auto ambient_image = im.prepare(light, t, &info);
  if (!ambient_image) return ambient_image.error();
  const uint16_t* ambient = *ambient_image ? (*ambient_image)->pixels.data() : nullptr;
  const bool spot = info.query.lit && light.cone_half_angle_deg.has_value();

  if (out->width != cam.width || out->height != cam.height || out->channels != 3)
    *out = Image(cam.width, cam.height, 3);
  const size_t row = size_t(cam.width) * 3;
  constexpr int kRows = 8;  // rows per task: a few tens of KiB, stays in cache between passes
  tbb::parallel_for(tbb::blocked_range<int>(0, cam.height, kRows), [&](auto r) {
    float* S = out->pixels.data();
    const float* K = nullptr;
    if (spot) {
      auto& rows = im.mask_rows.local();
      const size_t need = size_t(r.end() - r.begin()) * cam.width;
      if (rows.size() < need) rows.resize(need);
      spot_mask_rows(cam, m.domain, light, r.begin(), r.end(), rows.data());
      K = rows.data();
    }
    // Eq. 1 on these rows (M = 1 in the VV mode): fused into the method's pass where it can
    // (the blend's epilogue), else S then composite_span in place; with t = 0 and no cone, I = S.
    const Eq1Layers eq1{nullptr, K, ambient ? ambient + r.begin() * row : nullptr, t};
    if (t == 0.0f && !K) return im.fill_rows(info, r.begin(), r.end(), S);
    if (info.query.lit && im.producer->fill_rows_composited(r.begin(), r.end(), eq1, S)) return;
    im.fill_rows(info, r.begin(), r.end(), S);
    float* I = S + r.begin() * row;
    composite_span(I, nullptr, K, eq1.A, t, size_t(r.end() - r.begin()) * cam.width, I);
  });
  return info;
}

Expected<FrameInfo> Relighter::render_layers(const VirtualLight& light, FrameLayers* out) {
  Impl& im = *impl_;
  const Manifest& m = im.package->manifest();
  const Camera& cam = m.camera;
  FrameInfo info;
  // The ambient layer is always shown (t = 1 asks for it), whatever t composites it with.
  auto ambient = im.prepare(light, 1.0, &info);
  if (!ambient) return ambient.error();
  out->S = Image(cam.width, cam.height, 3);
  tbb::parallel_for(tbb::blocked_range<int>(0, cam.height, 8),
                    [&](auto r) { im.fill_rows(info, r.begin(), r.end(), out->S.pixels.data()); });
  out->M = Image(cam.width, cam.height, 1, 1.0f);
  out->K = Image(cam.width, cam.height, 1, 1.0f);
  if (info.query.lit && light.cone_half_angle_deg)
    spot_mask(cam, m.domain, light, out->K.pixels.data());
  out->A = *ambient ? to_float(**ambient) : Image(cam.width, cam.height, 3);
  out->I = Image(cam.width, cam.height, 3);
  composite({cam.width, cam.height, out->S.pixels.data(), out->M.pixels.data(),
             out->K.pixels.data(), out->A.pixels.data()},
            im.options.ambient_t, out->I.pixels.data());
  return info;
}

FrameInfo render_model(const FittedModel& model, const VirtualLight& light, Image* out) {
  FrameInfo info;
  LightQuery& q = info.query;
  const glm::dvec3 P = light.position;
  const double len = glm::length(P);
  auto finite = [](const glm::dvec3& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
  };
  if (!finite(P) || !finite(light.intensity)) {
    q.status = QueryStatus::kInvalidPose;
  } else if (!(len > 1e-12)) {
    q.status = QueryStatus::kZeroDirection;
  } else if (P.z >= 0) {
    q.status = QueryStatus::kBehindObject;
  }
  q.lit = q.status == QueryStatus::kOk;
  if (!q.lit) {
    *out = Image(model.width, model.height, 3);
    return info;
  }
  q.plane_point = P / len;
  q.index_point = P / len;
  info.model_direction = rig_to_rti_direction(P / len);
  model.evaluate(info.model_direction, light.intensity, out);
  return info;
}

}  // namespace vlight::lightfield
