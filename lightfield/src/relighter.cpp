#include "vlight/lightfield/relighter.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <optional>

#include "vlight/lightfield/blend.h"
#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/nearfield.h"
#include "vlight/lightfield/spot.h"

namespace vlight::lightfield {

Status RelightOptions::check() const {
  if (!(ambient_t >= 0.0 && ambient_t <= 1.0))
    return Error{"ambient: t must be in [0, 1]"};
  if (method.kind == MethodSpec::Kind::kKnn && (method.k < 1 || method.k > kMaxK))
    return Error{"method: K must be in 1.." + std::to_string(kMaxK)};
  if (method.kind == MethodSpec::Kind::kHsh && (method.order < 2 || method.order > 4))
    return Error{"method: the HSH order must be 2, 3 or 4"};
  return {};
}

struct Relighter::Impl {
  const Package* package = nullptr;
  RelightOptions options;
  LightGrid grid;
  std::unique_ptr<Interpolant> interpolant;  // image-weighting methods
  std::optional<FittedModel> model;          // fitted methods
  std::optional<NearfieldSelector> nearfield;
  std::vector<int> to_package;                    // grid sample -> package light
  std::vector<glm::dvec3> sample_scale;           // nearfield: per light, this frame
  std::vector<const uint16_t*> sample_pixels;     // nearfield: the used lights' images
  std::vector<uint16_t> zero_image;              // stand-ins: a light with nothing loaded yet
  // Per-thread spot-mask rows, allocated on a thread's first frame and reused.
  tbb::enumerable_thread_specific<std::vector<float>> mask_rows;

  explicit Impl(LightGrid g) : grid(std::move(g)) {}

  // The direction a fitted model is evaluated at: from the object centre to the (hull-clamped)
  // query point, as the lights' directions were taken for the fit.
  glm::dvec3 model_direction(const LightQuery& q) const {
    const LightDomain& d = grid.domain();
    if (d.kind == DomainKind::kDirectional) return rig_to_rti_direction(q.index_point);
    const glm::dvec3 p = d.origin + q.index_point.x * d.u_axis + q.index_point.y * d.v_axis;
    return rig_to_rti_direction(p - d.object_center);
  }

  // The grid sample whose image is used for `smp`: itself, or with stand-ins and its image not
  // loaded, the nearest loaded sample (-1: none yet). Records a stand-in in `info`.
  int image_sample(int smp, FrameInfo* info) const {
    if (!options.stand_ins || package->is_loaded(to_package[smp])) return smp;
    const glm::dvec3 at = grid.index_coord(smp);
    int best = -1;
    double best_d = 0.0;
    for (int i = 0; i < grid.size(); ++i) {
      if (!package->is_loaded(to_package[i])) continue;
      const glm::dvec3 d = grid.index_coord(i) - at;
      if (best < 0 || glm::dot(d, d) < best_d) best = i, best_d = glm::dot(d, d);
    }
    info->stand_ins.push_back({smp, best});
    return best;
  }

  // The selection for `light` and one blend input per weighted image, each photograph normalised
  // by the intensity and exposure it was captured with, all weights times `scale`. Returns the
  // number of inputs.
  Expected<int> select(const VirtualLight& light, double scale, FrameInfo* info,
                       BlendInput* inputs) {
    info->query = grid.query(light);
    if (model) {
      info->model_direction = model_direction(info->query);
      return 0;
    }
    if (nearfield) {
      // Per-pixel weights: prepare the lattice and load the lights it uses.
      auto scale_of = [&](int i) {
        const LightSample& s = grid.sample(i);
        glm::dvec3 v(0.0);
        for (int c = 0; c < 3; ++c) {
          const double captured = s.intensity[c] * s.exposure;
          const double x = scale * (captured > 0 ? light.intensity[c] / captured : 0.0);
          v[c] = std::isfinite(x) ? x : 0.0;
        }
        return v;
      };
      for (int i = 0; i < grid.size(); ++i) sample_scale[i] = scale_of(i);
      nearfield->prepare(light, info->query, sample_scale);
      // A stand-in is normalised by its own capture: the lattice is prepared again with its scale.
      const std::vector<int> used = nearfield->used_samples();
      std::vector<int> use(used.size());
      bool rescaled = false;
      for (size_t k = 0; k < used.size(); ++k) {
        use[k] = image_sample(used[k], info);
        if (use[k] >= 0 && use[k] != used[k]) {
          sample_scale[used[k]] = scale_of(use[k]);
          rescaled = true;
        }
      }
      if (rescaled) nearfield->prepare(light, info->query, sample_scale);
      for (size_t k = 0; k < used.size(); ++k) {
        if (use[k] < 0) {
          const Camera& c = package->manifest().camera;
          zero_image.resize(size_t(c.width) * c.height * 3, 0);
          sample_pixels[used[k]] = zero_image.data();
          continue;
        }
        auto img = package->image(to_package[use[k]]);
        if (!img) return img.error();
        sample_pixels[used[k]] = (*img)->pixels.data();
      }
      return 0;
    }
    interpolant->weights(info->query, &info->weights);
    int count = 0;
    for (const Weight& w : info->weights) {
      const int use = image_sample(w.sample, info);
      if (use < 0) continue;  // nothing loaded yet: this light is left out
      auto img = package->image(to_package[use]);
      if (!img) return img.error();
      const LightSample& s = grid.sample(use);
      BlendInput& in = inputs[count++];
      in.pixels = (*img)->pixels.data();
      for (int c = 0; c < 3; ++c) {
        const double captured = s.intensity[c] * s.exposure;
        const float v = float(scale * w.weight * (captured > 0 ? light.intensity[c] / captured : 0.0));
        in.weight[c] = std::isfinite(v) ? v : 0.0f;
      }
    }
    return count;
  }
};

Relighter::Relighter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Relighter::Relighter(Relighter&&) noexcept = default;
Relighter& Relighter::operator=(Relighter&&) noexcept = default;
Relighter::~Relighter() = default;

Expected<Relighter> Relighter::create(const Package& package, const RelightOptions& options) {
  if (Status s = options.check(); !s) return s.error();
  const auto& all = package.manifest().lights;
  std::vector<int> to_package = options.lights;
  if (to_package.empty())
    for (int i = 0; i < int(all.size()); ++i) to_package.push_back(i);
  std::vector<LightSample> samples;
  for (int i : to_package) {
    if (i < 0 || i >= int(all.size()))
      return Error{package.path().string() + ": lights: no light " + std::to_string(i)};
    samples.push_back(all[i]);
  }
  auto grid = LightGrid::build(package.manifest().domain, samples);
  if (!grid) return Error{package.path().string() + ": " + grid.message()};
  auto impl = std::make_unique<Impl>(std::move(*grid));
  impl->to_package = to_package;
  impl->package = &package;
  impl->options = options;
  if (options.method.fitted()) {
    FitOptions fo;
    fo.spec = options.method.model();
    fo.space = options.fit_space;
    fo.progress = options.progress;
    auto in = fit_input(package);
    if (!in) return in.error();
    FitInput subset;
    for (int i : to_package) {
      subset.images.push_back(in->images[i]);
      subset.directions_rti.push_back(in->directions_rti[i]);
      subset.scales.push_back(in->scales[i]);
    }
    auto model = fit_model(subset, fo);
    if (!model) return Error{package.path().string() + ": " + model.message()};
    model->source = package.path().string();
    impl->model = std::move(*model);
  } else if (options.method.kind == MethodSpec::Kind::kNearfield) {
    if (package.manifest().domain.kind != DomainKind::kPlanar)
      return Error{package.path().string() + ": nearfield needs a planar package (lights at "
                   "positions); this one is directional"};
    MethodSpec base;
    base.kind = MethodSpec::Kind::kDelaunay;
    impl->interpolant = make_interpolant(impl->grid, base);
    impl->nearfield.emplace(impl->grid, *impl->interpolant, package.manifest().camera);
    if (options.nearfield_depth) {
      auto depth = package.depth();
      if (!depth) return depth.error();
      impl->nearfield->set_depth(*depth);
    }
    impl->sample_scale.assign(impl->grid.size(), glm::dvec3(0.0));
    impl->sample_pixels.assign(impl->grid.size(), nullptr);
  } else {
    impl->interpolant = make_interpolant(impl->grid, options.method);
  }
  return Relighter(std::move(impl));
}

const LightGrid& Relighter::grid() const { return impl_->grid; }
const RelightOptions& Relighter::options() const { return impl_->options; }
void Relighter::set_ambient_t(double t) {
  impl_->options.ambient_t = std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 0.0;
}
const FittedModel* Relighter::model() const { return impl_->model ? &*impl_->model : nullptr; }
int Relighter::package_index(int grid_index) const { return impl_->to_package[grid_index]; }

size_t Relighter::bytes_held() const {
  const Impl& im = *impl_;
  size_t b = im.to_package.size() * (sizeof(int) + sizeof(glm::dvec3) + sizeof(void*));
  if (im.model)
    for (const HalfImage& p : im.model->planes) b += p.bytes();
  for (const auto& rows : im.mask_rows) b += rows.capacity() * sizeof(float);
  return b;
}

Expected<FrameInfo> Relighter::render(const VirtualLight& light, Image* out) {
  Impl& im = *impl_;
  const Manifest& m = im.package->manifest();
  const Camera& cam = m.camera;
  FrameInfo info;
  const float t = float(im.options.ambient_t);
  BlendInput inputs[kMaxBlendInputs];
  auto selected = im.select(light, 1.0 - t, &info, inputs);
  if (!selected) return selected.error();
  int count = *selected;
  const uint16_t* ambient = nullptr;
  if (t > 0 && im.options.stand_ins && !im.package->ambient_loaded()) {
    info.ambient_pending = true;
  } else if (t > 0) {
    auto a = im.package->ambient();
    if (!a) return a.error();
    ambient = (*a)->pixels.data();
  }
  const bool spot = info.query.lit && light.cone_half_angle_deg.has_value();
  const FittedModel* model = im.model && info.query.lit ? &*im.model : nullptr;
  const NearfieldSelector* nearfield = im.nearfield ? &*im.nearfield : nullptr;
  // Without a spot mask, Eq. 1 is one weighted sum: the ambient view is one more input (not
  // for a model, whose output is decoded from its fit space first, nor for nearfield).
  if (!spot && ambient && !model && !nearfield) {
    inputs[count].pixels = ambient;
    inputs[count].weight[0] = inputs[count].weight[1] = inputs[count].weight[2] = t;
    ++count;
    ambient = nullptr;
  }

  if (out->width != cam.width || out->height != cam.height || out->channels != 3)
    *out = Image(cam.width, cam.height, 3);
  const size_t row = size_t(cam.width) * 3;
  constexpr int kRows = 8;  // rows per task: a few tens of KiB, stays in cache between passes
  tbb::parallel_for(tbb::blocked_range<int>(0, cam.height, kRows), [&](auto r) {
    float* dst = out->pixels.data();
    if (model)
      model->evaluate_rows(info.model_direction, (1.0 - t) * light.intensity, r.begin(), r.end(), dst);
    else if (nearfield)
      nearfield->blend_rows(r.begin(), r.end(), im.sample_pixels, dst);
    else
      blend_span(inputs, count, r.begin() * row, r.end() * row, dst);
    if (!spot && !ambient) return;
    const float* K = nullptr;
    if (spot) {
      auto& rows = im.mask_rows.local();
      const size_t need = size_t(r.end() - r.begin()) * cam.width;
      if (rows.size() < need) rows.resize(need);
      spot_mask_rows(cam, m.domain, light, r.begin(), r.end(), rows.data());
      K = rows.data();
    }
    mask_and_ambient_span(dst + r.begin() * row, K, ambient ? ambient + r.begin() * row : nullptr,
                          t, size_t(r.end() - r.begin()) * cam.width);
  });
  return info;
}

Expected<FrameInfo> Relighter::render_layers(const VirtualLight& light, FrameLayers* out) {
  Impl& im = *impl_;
  const Manifest& m = im.package->manifest();
  const Camera& cam = m.camera;
  FrameInfo info;
  BlendInput inputs[kMaxBlendInputs];
  auto selected = im.select(light, 1.0, &info, inputs);
  if (!selected) return selected.error();
  const int count = *selected;
  const HalfImage* ambient = nullptr;
  if (im.options.stand_ins && !im.package->ambient_loaded()) {
    info.ambient_pending = true;
  } else {
    auto a = im.package->ambient();
    if (!a) return a.error();
    ambient = *a;
  }
  out->S = Image(cam.width, cam.height, 3);
  if (im.model && info.query.lit)
    im.model->evaluate(info.model_direction, light.intensity, &out->S);
  else if (im.nearfield)
    tbb::parallel_for(tbb::blocked_range<int>(0, cam.height, 8), [&](auto r) {
      im.nearfield->blend_rows(r.begin(), r.end(), im.sample_pixels, out->S.pixels.data());
    });
  else
    blend(inputs, count, out->S.size(), out->S.pixels.data());
  out->M = Image(cam.width, cam.height, 1, 1.0f);
  out->K = Image(cam.width, cam.height, 1, 1.0f);
  if (info.query.lit && light.cone_half_angle_deg) spot_mask(cam, m.domain, light, out->K.pixels.data());
  out->A = ambient ? to_float(*ambient) : Image(cam.width, cam.height, 3);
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
