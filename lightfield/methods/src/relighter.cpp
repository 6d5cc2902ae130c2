#include "vlight/lightfield/relighter.h"

#include <algorithm>
#include <cmath>
#include <optional>

#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/spot.h"

namespace vlight::lightfield {

Status RelightOptions::check() const {
  if (!(ambient_t >= 0.0 && ambient_t <= 1.0)) return Error{"ambient: t must be in [0, 1]"};
  if (!method.entry) return Error{"method: none"};
  const MethodEntry& e = *method.entry;
  if (!e.parameter.empty() &&
      (method.parameter < e.min_parameter || method.parameter > e.max_parameter) &&
      !(method.parameter == 0 && e.default_parameter == 0))
    return Error{"method: " + std::string(e.parameter) + " must be in " +
                 std::to_string(e.min_parameter) + ".." + std::to_string(e.max_parameter)};
  if (!(kernel_width >= 0 && std::isfinite(kernel_width)))
    return Error{"kernel width: must be a finite number >= 0"};
  if (!(kernel_lambda >= 0 && std::isfinite(kernel_lambda)))
    return Error{"kernel lambda: must be a finite number >= 0"};
  return {};
}

namespace {

// The VV mode's producer (frame.h): the whole-image query, the method's S (black when the light
// lights nothing), the spot mask K of its cone over the package's light domain, M = 1, and the
// package's ambient view A.
class VvFrame final : public FrameProducer {
 public:
  VvFrame(const Package& package, const LightGrid& grid, std::unique_ptr<FrameProducer> method,
          bool stand_ins)
      : package_(package), grid_(grid), method_(std::move(method)), stand_ins_(stand_ins) {}

  // Whether the next frames need A (t > 0, or their layers are shown); read only then.
  void want_ambient(bool want) { want_ambient_ = want; }
  FrameProducer& method() const { return *method_; }

  Status prepare(const VirtualLight& light, FrameInfo* info) override {
    const Camera& cam = package_.manifest().camera;
    info->query = grid_.query(light);
    if (Status s = method_->prepare(light, info); !s) return s;
    light_ = light;
    lit_ = info->query.lit;
    FrameLayout& L = info->layout;
    L.width = cam.width;
    L.height = cam.height;
    L.K = lit_ && light.cone_half_angle_deg.has_value();
    if (!want_ambient_) return {};
    if (stand_ins_ && !package_.ambient_loaded()) {
      info->ambient_pending = true;
      return {};
    }
    auto a = package_.ambient();
    if (!a) return a.error();
    L.A_half = (*a)->pixels.data();
    return {};
  }
  void fill_masks(int y0, int y1, float* M, float* K) const override {
    (void)M;
    const Manifest& m = package_.manifest();
    if (K) spot_mask_rows(m.camera, m.domain, light_, y0, y1, K);
  }
  void fill_rows(int y0, int y1, float* S) const override {
    const size_t row = size_t(package_.manifest().camera.width) * 3;
    if (lit_)
      method_->fill_rows(y0, y1, S);
    else
      std::fill(S + y0 * row, S + y1 * row, 0.0f);
  }
  bool fill_rows_composited(int y0, int y1, const Eq1Layers& eq1, float* I) const override {
    return lit_ && method_->fill_rows_composited(y0, y1, eq1, I);
  }
  size_t bytes_held() const override { return method_->bytes_held(); }
  const FittedModel* model() const override { return method_->model(); }
  MethodTuning tuning() const override { return method_->tuning(); }

 private:
  const Package& package_;
  const LightGrid& grid_;
  std::unique_ptr<FrameProducer> method_;
  bool stand_ins_ = false;
  bool want_ambient_ = false;
  VirtualLight light_;
  bool lit_ = false;
};

}  // namespace

struct Relighter::Impl {
  const Package* package = nullptr;
  RelightOptions options;
  LightGrid grid;
  std::vector<int> to_package;  // grid sample -> package light
  std::unique_ptr<VvFrame> frame;
  FrameDriver driver;

  explicit Impl(LightGrid g) : grid(std::move(g)) {}
};

Relighter::Relighter(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Relighter::Relighter(Relighter&&) noexcept = default;
Relighter& Relighter::operator=(Relighter&&) noexcept = default;
Relighter::~Relighter() = default;

Status apply_recommendation(const Package& package, RelightOptions* options) {
  const auto& rec = package.manifest().recommendation;
  if (!rec) return {};
  auto spec = parse_method(rec->method);
  if (!spec)
    return Error{(package.path() / "manifest.json").string() +
                 ": recommendation.method: " + spec.message()};
  options->method = *spec;
  options->kernel_width = rec->kernel_width;
  options->kernel_lambda = rec->kernel_lambda;
  options->model_file = rec->model;
  return {};
}

namespace {

// What every method is built from: the lights in use as a grid, and the working space.
struct MethodSetup {
  LightGrid grid;
  std::vector<int> to_package;  // grid sample -> package light
  FitSpace space = FitSpace::kLinear;
};

Expected<MethodSetup> method_setup(const Package& package, const RelightOptions& options) {
  if (Status s = options.check(); !s) return s.error();
  const Manifest& manifest = package.manifest();
  const auto& all = manifest.lights;
  if (!options.method.supports(manifest.domain.kind))
    return Error{package.path().string() + ": " + options.method.name() + " needs a " +
                 (options.method.traits().planar ? "planar package (lights at positions)"
                                                 : "directional package (light directions)") +
                 "; this one is " + to_string(manifest.domain.kind)};
  const FitSpace space =
      options.space.value_or(options.method.space.value_or(options.method.traits().default_space));
  if (space == FitSpace::kDisplay && !options.method.traits().display_space)
    return Error{package.path().string() + ": " + options.method.name() +
                 " blends scene-linear values only (use --space linear)"};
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
  return MethodSetup{std::move(*grid), std::move(to_package), space};
}

MethodContext method_context(const Package& package, const LightGrid& grid,
                             const std::vector<int>& to_package, FitSpace space,
                             const RelightOptions& options) {
  return MethodContext{.package = package,
                       .grid = grid,
                       .to_package = to_package,
                       .parameter = options.method.parameter,
                       .space = space,
                       .kernel_width = options.kernel_width,
                       .kernel_lambda = options.kernel_lambda,
                       .progress = options.progress,
                       .nearfield_depth = options.nearfield_depth,
                       .stand_ins = options.stand_ins,
                       .model_file = options.model_file};
}

}  // namespace

Expected<FittedModel> build_model(const Package& package, const RelightOptions& options) {
  if (!options.method.entry->make_model)
    return Error{options.method.name() +
                 " is not a per-pixel model: only ptm, hsh:N and kernel[:K] have a model file "
                 "(neural's is trained: vlight export --method neural)"};
  // kernel:K's planes read every image and hold them while they build (as in create below); a
  // fit streams its own through the budget.
  std::optional<Package::FrameScope> building;
  if (!options.method.entry->traits.fitted) building.emplace(package);
  auto setup = method_setup(package, options);
  if (!setup) return setup.error();
  return options.method.entry->make_model(
      method_context(package, setup->grid, setup->to_package, setup->space, options));
}

Expected<Relighter> Relighter::create(const Package& package, const RelightOptions& options) {
  // The flow fields' estimate and a display-space blend's planes read many images and hold
  // them while they build: nothing is evicted meanwhile (a frame on another thread, the
  // viewer's loader), whatever the budget. A fit streams its images through the budget instead
  // (fit_package_lights), a chunk at a time.
  std::optional<Package::FrameScope> building;
  if (!(options.method.entry && options.method.entry->traits.fitted)) building.emplace(package);
  auto setup = method_setup(package, options);
  if (!setup) return setup.error();
  auto impl = std::make_unique<Impl>(std::move(setup->grid));
  impl->to_package = std::move(setup->to_package);
  impl->package = &package;
  impl->options = options;
  const MethodContext context =
      method_context(package, impl->grid, impl->to_package, setup->space, options);
  auto producer = options.method.entry->make(context);
  if (!producer) return producer.error();
  impl->frame =
      std::make_unique<VvFrame>(package, impl->grid, std::move(*producer), options.stand_ins);
  return Relighter(std::move(impl));
}

const LightGrid& Relighter::grid() const { return impl_->grid; }
const RelightOptions& Relighter::options() const { return impl_->options; }
void Relighter::set_ambient_t(double t) {
  impl_->options.ambient_t = std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 0.0;
}
const FittedModel* Relighter::model() const { return impl_->frame->model(); }
MethodTuning Relighter::tuning() const { return impl_->frame->tuning(); }
int Relighter::package_index(int grid_index) const { return impl_->to_package[grid_index]; }

void Relighter::prefetch(const VirtualLight& light) const {
  const Impl& im = *impl_;
  const LightQuery q = im.grid.query(light);
  if (!q.lit) return;
  int idx[kPrefetchImages];
  double dist[kPrefetchImages];
  const int k = im.grid.knn(q.index_point, kPrefetchImages, idx, dist);
  for (int j = 0; j < k; ++j) (void)im.package->image(im.to_package[size_t(idx[j])]);
}

size_t Relighter::bytes_held() const {
  const Impl& im = *impl_;
  return im.to_package.size() * sizeof(int) + im.frame->bytes_held() + im.driver.bytes_held();
}

Expected<FrameInfo> Relighter::render(const VirtualLight& light, Image* out) {
  Impl& im = *impl_;
  const Package::FrameScope scope(*im.package);  // its images stay while the frame uses them
  im.frame->want_ambient(im.options.ambient_t > 0);
  return im.driver.render(*im.frame, light, im.options.ambient_t, out);
}

Expected<FrameInfo> Relighter::render(const VirtualLight& light, std::span<float> out) {
  Impl& im = *impl_;
  const Package::FrameScope scope(*im.package);
  im.frame->want_ambient(im.options.ambient_t > 0);
  return im.driver.render(*im.frame, light, im.options.ambient_t, out);
}

Expected<FrameInfo> Relighter::render_layers(const VirtualLight& light, FrameLayers* out) {
  Impl& im = *impl_;
  const Package::FrameScope scope(*im.package);
  im.frame->want_ambient(true);  // the ambient layer is shown, whatever t composites it with
  return im.driver.render_layers(*im.frame, light, im.options.ambient_t, out);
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
