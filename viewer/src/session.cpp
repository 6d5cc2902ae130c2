#include "vlight/viewer/session.h"

#include <tbb/parallel_for.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <future>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

#include "vlight/lightfield/package.h"
#include "vlight/lightfield/pose_path.h"
#include "vlight/modes/modes.h"
#include "vlight/modes/runner.h"
#include "vlight/viewer/osc.h"

namespace vlight::viewer {
namespace lf = vlight::lightfield;

Status ViewerOptions::check() const {
  if (mode != "vv" && mode != "rv" && mode != "vr") return Error{"--mode: use vv, rv or vr"};
  if (mode == "vv" && package.empty()) return Error{"PACKAGE: no package given (or --mode rv|vr)"};
  if (mode != "vv" && !package.empty())
    return Error{"PACKAGE: --mode " + mode + " relights a world, not a package"};
  if (mode == "rv" && model.empty() == camera.empty())
    return Error{"--mode rv: give --model (rigid) or --camera (non-rigid)"};
  if (mode == "rv" && !camera.empty() && intrinsics.empty())
    return Error{"--camera goes with --intrinsics"};
  if (mode == "vr" && (model.empty() || projector.empty()))
    return Error{"--mode vr: give --model and --projector"};
  if (mode == "vv" && (!model.empty() || !camera.empty() || !projector.empty() || !world.empty()))
    return Error{"--model, --camera, --projector and --world go with --mode rv or vr"};
  if (!model_pose.empty() && model_position) return Error{"--model-pose and --model-at: give one"};
  modes::ShadowOptions so;
  so.t1 = t1, so.t2 = t2, so.m0 = m0, so.ambient_t = ambient_t, so.shadow_size = shadow_size;
  if (Status s = so.check(); !s) return s;
  if (!(ambient_level < 1e6) || (ambient_level < 0 && ambient_level != -1.0))
    return Error{"--ambient-level: must be in [0, 1e6)"};
  if (!(soft_edge_px >= 0 && soft_edge_px <= 512))
    return Error{"--soft-edge: must be in [0, 512] pixels"};
  if (cone_deg && !(*cone_deg > 0 && *cone_deg < 90))
    return Error{"--cone: must be in (0, 90) degrees"};
  if (!(ambient_t >= 0 && ambient_t <= 1)) return Error{"--ambient: t must be in [0, 1]"};
  if (!(falloff >= 0 && falloff <= 1)) return Error{"--falloff: must be in [0, 1]"};
  if (osc_port < -1 || osc_port > 65535) return Error{"--osc: port must be in 0..65535"};
  if (frames < 0) return Error{"--frames: must be at least 1"};
  if (!(student_above_ms < 1e9)) return Error{"--student-above: must be a number of ms below 1e9"};
  if (!screenshot.empty() && frames == 0) return Error{"--screenshot goes with --frames N"};
  if (!screenshot.empty() && screenshot.extension() != ".png" && screenshot.extension() != ".PNG")
    return Error{"--screenshot: '" + screenshot.string() + "' must end in .png"};
  if (direction && !position) return Error{"--dir goes with --pos"};
  if (direction && !(glm::length(*direction) > 0)) return Error{"--dir: zero-length direction"};
  for (const auto& m : methods)
    if (auto spec = lf::parse_method(m); !spec) return Error{"--methods: " + spec.message()};
  return {};
}

// The default set, and the package's recommendation (eval --auto --save) when it has one.
std::vector<std::string> default_methods(const lf::Manifest& manifest) {
  std::vector<std::string> names = lf::default_method_names(manifest.domain.kind);
  if (manifest.recommendation && lf::parse_method(manifest.recommendation->method) &&
      std::find(names.begin(), names.end(), manifest.recommendation->method) == names.end())
    names.push_back(manifest.recommendation->method);
  return names;
}

lf::Image layers_mosaic(const lf::FrameLayers& L) {
  const int w = L.S.width, h = L.S.height;
  lf::Image out(5 * w, h, 3);
  const lf::Image* panels[5] = {&L.S, &L.M, &L.K, &L.A, &L.I};
  for (int p = 0; p < 5; ++p) {
    const lf::Image& src = *panels[p];
    if (src.width != w || src.height != h) continue;
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        for (int c = 0; c < 3; ++c)
          out.at(p * w + x, y, c) = src.at(x, y, src.channels == 3 ? c : 0);
  }
  return out;
}

namespace {

// What a frame shows; a frame is recomputed only when this changes.
struct FrameKey {
  lf::VirtualLight light;
  std::string method;
  double ambient_t = 0;
  bool layers = false;
  int loaded = -1;
  bool ambient_loaded = false;
  // `loads`: whether images loaded since count (only for a frame that used stand-ins).
  bool same(const FrameKey& o, bool loads) const {
    return light.position == o.light.position && light.direction == o.light.direction &&
           light.cone_half_angle_deg == o.light.cone_half_angle_deg &&
           light.falloff == o.light.falloff && method == o.method && ambient_t == o.ambient_t &&
           layers == o.layers &&
           (!loads || (loaded == o.loaded && ambient_loaded == o.ambient_loaded));
  }
};

bool same_pose(const lf::VirtualLight& a, const lf::VirtualLight& b) {
  return a.position == b.position && a.direction == b.direction &&
         a.cone_half_angle_deg == b.cone_half_angle_deg;
}

}  // namespace

struct ViewerSession::Impl {
  ViewerOptions options;
  std::unique_ptr<lf::Package> package;
  std::optional<lf::LightGrid> grid;  // every light of the package: the map, the loader's order
  std::unique_ptr<FlashlightController> controller;
  std::map<std::string, std::unique_ptr<lf::Relighter>> relighters;
  std::string shown_method;
  std::string preparing;
  std::map<std::string, std::string> method_errors;  // methods that cannot be built, and why
  std::future<Expected<lf::Relighter>> pending;
  std::unique_ptr<OscReceiver> osc;
  uint64_t osc_seen = 0;
  std::vector<lf::VirtualLight> path;
  size_t path_index = 0;
  std::string pose_source = "start";
  std::vector<lf::VirtualLight> recorded;
  std::optional<FrameKey> last_key;
  // neural's student while the light moves (ViewerOptions::student_above_ms).
  std::unique_ptr<lf::Relighter> student;
  bool student_tried = false;
  bool student_shown = false;  // the last frame is the student's: the teacher's when still
  double teacher_ms = 0;       // the teacher's last frame
  std::chrono::steady_clock::time_point last_move;
  bool final_frame = false;  // wait_ready: the next frame is the teacher's
  lf::Image frame;
  lf::FrameLayers layers;
  FrameReport report;

  // rv / vr: the modes runner (the same as `vlight rv` / `vlight vr`'s).
  std::unique_ptr<modes::ModeRunner> mode;
  std::string mode_name;
  uint64_t object_seen = 0;
  lf::Camera camera;  // the frame's

  // The background loader: images nearest the current query first, then the ambient view.
  std::thread loader;
  std::atomic<bool> stop{false};
  std::atomic<int> loaded_count{0};
  std::mutex mutex;  // guards focus, load_error and loader_idle
  glm::dvec3 focus{0.0};
  // With a cache budget the package does not fit: the loader keeps the images nearest the
  // focus and idles (loader_idle) until the focus moves.
  std::condition_variable loader_cv;
  bool loader_idle = false, loader_done = false;
  // focus_gen counts focus changes; idle_gen is the one the loader last finished with.
  uint64_t focus_gen = 0, idle_gen = 0;
  std::optional<glm::dvec3> last_query;  // the previous frame's query (the motion's estimate)
  std::string load_error;
  std::function<void()> wake;  // guarded by mutex

  void wake_up() {
    std::function<void()> w;
    {
      std::lock_guard<std::mutex> lock(mutex);
      w = wake;
    }
    if (w) w();
  }

  ~Impl() {
    stop = true;
    loader_cv.notify_all();
    if (loader.joinable()) loader.join();
    if (pending.valid()) pending.wait();
  }

  // Images nearest the focus first. Without a budget (or one the package fits in) every image,
  // then the ambient view, and the thread ends. Within a smaller budget, the nearest ones it
  // holds: an image nearer the focus than the farthest held is read and the farthest dropped
  // (Package::trim, by distance); then it idles until the focus moves.
  void load_in_background() {
    const int n = grid->size();
    const uint64_t budget = package->cache_budget(), one = package->image_bytes();
    std::vector<char> failed(n, 0);
    // Every frame's ambient term: an ambient.exr first (one image); the mean of the images,
    // which reads them all, last.
    bool ambient_done = false;
    if (package->manifest().ambient) {
      if (auto a = package->ambient(); !a) {
        std::lock_guard<std::mutex> lock(mutex);
        if (load_error.empty()) load_error = a.message();
      }
      ambient_done = true;
    }
    while (!stop) {
      glm::dvec3 at;
      uint64_t gen = 0;
      {
        std::lock_guard<std::mutex> lock(mutex);
        at = focus;
        gen = focus_gen;
      }
      auto distance = [&](int i) {
        const glm::dvec3 d = grid->index_coord(i) - at;
        return glm::dot(d, d);
      };
      // The kBatch nearest images not in memory, read together on the pool's threads.
      constexpr int kBatch = 4;
      std::vector<std::pair<double, int>> missing;
      int loaded = 0;
      double far_d = -1;
      for (int i = 0; i < n; ++i) {
        if (package->is_loaded(i)) {
          ++loaded;
          far_d = std::max(far_d, distance(i));
        } else if (!failed[i]) {
          missing.push_back({distance(i), i});
        }
      }
      const size_t batch = std::min<size_t>(kBatch, missing.size());
      std::partial_sort(missing.begin(), missing.begin() + batch, missing.end());
      missing.resize(batch);
      // A full cache takes nearer images only.
      if (budget > 0 && package->cache_bytes() + one > budget)
        missing.erase(std::remove_if(missing.begin(), missing.end(),
                                     [&](const auto& m) { return !(m.first < far_d); }),
                      missing.end());
      const int best = missing.empty() ? -1 : missing[0].second;
      if (best < 0) {
        // The mean of the images, when the package has no ambient.exr and does not fit the
        // budget, would read every image once more (minutes at 10^4 lights of 1920x1080, deaf to
        // the window closing): left out, the frames' ambient term stays pending.
        if (!ambient_done && budget > 0 && uint64_t(n) * one > budget) ambient_done = true;
        if (!ambient_done) {
          // The ambient view (the mean of the images when the package has no ambient.exr).
          if (auto a = package->ambient(); !a) {
            std::lock_guard<std::mutex> lock(mutex);
            if (load_error.empty()) load_error = a.message();
          }
          ambient_done = true;
          wake_up();
          continue;
        }
        if (budget == 0 || loaded + int(std::count(failed.begin(), failed.end(), 1)) == n)
          return;  // everything that can be is in memory
        std::unique_lock<std::mutex> lock(mutex);
        loader_idle = true;
        idle_gen = gen;
        loader_cv.notify_all();
        loader_cv.wait_for(lock, std::chrono::milliseconds(50),
                           [&] { return stop.load() || focus_gen != gen; });
        loader_idle = false;
        continue;
      }
      std::vector<std::string> errors(missing.size());
      tbb::parallel_for(size_t(0), missing.size(), [&](size_t k) {
        if (auto img = package->image(missing[k].second); !img) errors[k] = img.message();
      });
      for (size_t k = 0; k < missing.size(); ++k) {
        if (errors[k].empty()) {
          ++loaded_count;
          continue;
        }
        failed[missing[k].second] = 1;
        std::lock_guard<std::mutex> lock(mutex);
        if (load_error.empty()) load_error = errors[k];
      }
      if (budget > 0) package->trim([&](int i) { return -distance(i); });
      wake_up();
    }
  }

  Expected<std::unique_ptr<lf::Relighter>> build(const std::string& name) const {
    auto spec = lf::parse_method(name);
    if (!spec) return spec.error();
    lf::RelightOptions ro;
    ro.method = *spec;
    const auto& rec = package->manifest().recommendation;
    if (rec && rec->method == name) {  // with the width and lambda it was measured with
      ro.kernel_width = rec->kernel_width;
      ro.kernel_lambda = rec->kernel_lambda;
    }
    // A trained method's model file (neural): the recommendation's serves neural and its student.
    if (rec && spec->traits().trained) {
      auto rs = lf::parse_method(rec->method);
      if (rs && rs->traits().trained) ro.model_file = rec->model;
    }
    ro.stand_ins = options.background_loading;  // t is set per frame
    auto r = lf::Relighter::create(*package, ro);
    if (!r) return r.error();
    return std::make_unique<lf::Relighter>(std::move(*r));
  }

  // The relighter for the controller's method: built at once for image-weighting methods; a fit
  // (ptm, hsh:N) is built on a thread while the previous method goes on showing. A method that
  // cannot be built is reported (per method) and not tried again.
  lf::Relighter* relighter() {
    const std::string& want = controller->method();
    if (pending.valid() && pending.wait_for(std::chrono::seconds(0)) == std::future_status::ready) {
      auto r = pending.get();
      if (r)
        relighters[preparing] = std::make_unique<lf::Relighter>(std::move(*r));
      else
        method_errors[preparing] = preparing + ": " + r.message();
      preparing.clear();
    }
    if (!relighters.count(want) && !pending.valid() && !method_errors.count(want)) {
      auto spec = lf::parse_method(want);
      // A display-space blend reads every image too (light_space.cpp).
      const bool display =
          spec && spec->space.value_or(spec->traits().default_space) == lf::FitSpace::kDisplay;
      if (spec && (spec->fitted() || spec->traits().reads_all_images || display)) {
        preparing = want;
        // Reads only the package and the options, both fixed while the session lives.
        pending = std::async(std::launch::async, [this, want]() -> Expected<lf::Relighter> {
          Expected<lf::Relighter> result = Error{"not built"};
          try {
            auto r = build(want);
            result =
                r ? Expected<lf::Relighter>(std::move(**r)) : Expected<lf::Relighter>(r.error());
          } catch (const std::exception& e) {
            result = Error{std::string("the fit failed: ") + e.what()};
          }
          wake_up();
          return result;
        });
      } else {
        auto r = build(want);
        if (r)
          relighters[want] = std::move(*r);
        else
          method_errors[want] = want + ": " + r.message();
      }
    }
    if (relighters.count(want)) shown_method = want;
    auto e = method_errors.find(want);
    report.method_error = e == method_errors.end() ? "" : e->second;
    auto it = relighters.find(shown_method);
    return it == relighters.end() ? nullptr : it->second.get();
  }

  // neural's student, for frames while the light moves (ViewerOptions::student_above_ms): from
  // the same model file, built on first use; null when the model has none (not tried again).
  lf::Relighter* student_relighter() {
    if (!student_tried) {
      student_tried = true;
      if (auto r = build("neural-student")) student = std::move(*r);
    }
    return student.get();
  }

  // rv / vr: the world, the object and the filmed frames or the projector; `domain` for the
  // controller (the light plane z = 0, aimed at the world's object centre).
  Status open_mode(lf::LightDomain* domain) {
    modes::ModeOptions mo;
    mo.mode = options.mode == "vr"     ? modes::Mode::kVr
              : options.camera.empty() ? modes::Mode::kRvRigid
                                       : modes::Mode::kRvFilmed;
    mo.world = options.world;
    mo.ambient_level = options.ambient_level;
    mo.model = options.model;
    mo.model_scale = options.model_scale;
    if (!options.model_pose.empty()) {
      auto poses = modes::read_object_poses(options.model_pose);
      if (!poses) return poses.error();
      mo.poses = std::move(*poses);
    } else if (options.model_position) {
      modes::ObjectPose pose;
      pose.position = *options.model_position;
      pose.rotation_deg = options.model_rotation_deg.value_or(glm::dvec3(0.0));
      mo.poses = {pose};
    }
    mo.camera = options.camera;
    mo.intrinsics = options.intrinsics;
    mo.projector = options.projector;
    mo.soft_edge_px = options.soft_edge_px;
    mo.room = true;             // vr: L shows the room the frame lights
    mo.hold_last_frame = true;  // rv filmed: the last filmed frame stands when they end
    mo.shadow.t1 = options.t1, mo.shadow.t2 = options.t2, mo.shadow.m0 = options.m0;
    mo.shadow.shadow_size = options.shadow_size;
    mo.shadow.ambient_t = options.ambient_t;
    auto runner = modes::ModeRunner::open(mo);
    if (!runner) return runner.error();
    mode = std::move(*runner);
    mode_name = modes::to_string(mode->mode());
    domain->object_center = mode->scene().object_center;
    camera = mode->frame_camera();  // vr: the projector's (L: the room it lights)
    return {};
  }

  // One frame of rv / vr: the object's pose (tracker, CSV, fixed), then the runner's frame.
  Expected<bool> step_mode(const lf::VirtualLight& light) {
    if (osc) {
      uint64_t seq = 0;
      auto pose = osc->latest_object(&seq);
      if (pose && seq != object_seen) {
        object_seen = seq;
        modes::ObjectPose p;
        p.position = pose->position;
        p.rotation_deg = pose->rotation_deg;
        mode->set_object_pose(p);
      }
    }
    const modes::ObjectPose& pose = mode->advance_pose();
    // Nothing new (filmed frames always are): the last frame stands.
    const bool filmed = mode->mode() == modes::Mode::kRvFilmed;
    const FrameKey key{light, mode_name, report.ambient_t, report.layers, 0, false};
    if (!filmed && last_key && last_key->same(key, false) &&
        pose.position == report.object_position &&
        pose.rotation_deg == report.object_rotation_deg && report.rendered > 0)
      return false;
    last_key = key;
    mode->set_ambient_t(report.ambient_t);
    modes::ModeFrame info;
    const bool vr = mode->mode() == modes::Mode::kVr;
    auto more = mode->step(light, &info, vr && report.layers);
    if (!more) return more.error();
    if (!*more) return false;  // the filmed frames ended: the last frame stands
    report.object_position = info.object_pose.position;
    report.object_rotation_deg = info.object_pose.rotation_deg;
    report.shadow_fraction = info.shadow_fraction;
    if (info.dark_fraction) report.dark_fraction = *info.dark_fraction;
    if (vr)
      frame = report.layers ? mode->layers().I : mode->frame();
    else
      frame = report.layers ? layers_mosaic(mode->layers()) : mode->frame();
    return true;
  }

  // A new tracker pose takes over from the path and the mouse.
  void take_tracker_pose() {
    if (!osc) return;
    uint64_t seq = 0;
    auto pose = osc->latest(&seq);
    if (pose && seq != osc_seen) {
      osc_seen = seq;
      if (controller->set_pose(pose->position, pose->direction, pose->cone_deg)) {
        pose_source = "osc";
        path.clear();
      }
    }
  }

  // This frame's light: the path's next pose (one per shown frame), else the controller's.
  lf::VirtualLight next_light() {
    lf::VirtualLight light;
    if (!path.empty()) {
      light = path[path_index % path.size()];
      ++path_index;
      pose_source = "path";
    } else {
      light = controller->state().light;
    }
    light.falloff = options.falloff;
    return light;
  }
};

ViewerSession::ViewerSession() : impl_(std::make_unique<Impl>()) {}
ViewerSession::~ViewerSession() = default;

Expected<std::unique_ptr<ViewerSession>> ViewerSession::open(const ViewerOptions& options) {
  if (Status s = options.check(); !s) return s.error();
  std::unique_ptr<ViewerSession> session(new ViewerSession());
  Impl& im = *session->impl_;
  im.options = options;
  lf::LightDomain domain;
  glm::dvec2 half(0.4, 0.3);
  std::vector<std::string> methods;
  if (options.mode == "vv") {
    auto pkg = lf::Package::open(options.package);
    if (!pkg) return pkg.error();
    im.package = std::make_unique<lf::Package>(std::move(*pkg));
    im.package->set_cache_budget(options.cache_budget);
    const lf::Manifest& m = im.package->manifest();
    auto grid = lf::LightGrid::build(m.domain, m.lights);
    if (!grid) return Error{options.package.string() + ": " + grid.message()};
    im.grid.emplace(std::move(*grid));
    // The viewport maps onto the lights' extent on the plane, with a margin.
    half = glm::dvec2(0.0);
    for (int i = 0; i < im.grid->size(); ++i) {
      const glm::dvec3 c = im.grid->index_coord(i);
      half = glm::max(half, glm::abs(glm::dvec2(c)));
    }
    half = glm::max(half * 1.1, glm::dvec2(1e-3));
    domain = m.domain;
    methods = options.methods.empty() ? default_methods(m) : options.methods;
    im.camera = m.camera;
  } else {
    if (Status s = im.open_mode(&domain); !s) return s.error();
    methods = {im.mode_name};
  }
  im.controller = std::make_unique<FlashlightController>(domain, half, methods);
  im.controller->set_viewport(im.camera.width, im.camera.height);
  im.controller->set_defaults(options.cone_deg, options.ambient_t);
  im.controller->key(Key::kReset);
  if (options.methods.empty()) {  // start where `vlight render` does: recommended or default
    std::string first(lf::kDefaultMethod);
    if (im.package && im.package->manifest().recommendation &&
        lf::parse_method(im.package->manifest().recommendation->method))
      first = im.package->manifest().recommendation->method;
    const auto it = std::find(methods.begin(), methods.end(), first);
    if (it != methods.end()) im.controller->set_method(int(it - methods.begin()));
  }
  if (options.layers) im.controller->key(Key::kLayers);
  if (options.position) {
    const glm::dvec3 d = options.direction.value_or(domain.object_center - *options.position);
    if (!im.controller->set_pose(*options.position, d, options.cone_deg))
      return Error{"--pos: the pose is not usable (zero or non-finite direction)"};
  }
  if (!options.path.empty()) {
    auto path = lf::read_pose_path(options.path, options.path_cone_deg);
    if (!path) return path.error();
    if (path->empty()) return Error{options.path.string() + ": no poses"};
    im.path = std::move(*path);
  }
  if (!options.record.empty()) {  // refuse a recording that could not be written, before it starts
    std::error_code ec;
    const auto dir = options.record.has_parent_path() ? options.record.parent_path()
                                                      : std::filesystem::path(".");
    if (!std::filesystem::is_directory(dir, ec) || ::access(dir.c_str(), W_OK) != 0)
      return Error{options.record.string() +
                   ": --record: the folder does not exist or cannot be written"};
  }
  if (options.osc_port >= 0) {
    auto osc = OscReceiver::start(options.osc_port, options.osc_bind);
    if (!osc) return osc.error();
    im.osc = std::move(*osc);
    im.report.osc_port = im.osc->port();
  }
  if (!im.package) return session;
  im.report.total = im.package->size();
  if (options.background_loading) {
    im.loader = std::thread([&im] {
      im.load_in_background();
      {
        std::lock_guard<std::mutex> lock(im.mutex);
        im.loader_done = true;
      }
      im.loader_cv.notify_all();
    });
  } else {
    // Everything up front: the first image that cannot be read is the error.
    std::vector<std::string> errors(im.package->size());
    tbb::parallel_for(0, im.package->size(), [&](int i) {
      if (auto r = im.package->image(i); !r) errors[i] = r.message();
    });
    for (const auto& e : errors)
      if (!e.empty()) return Error{e};
    if (auto a = im.package->ambient(); !a) return a.error();
    im.loaded_count = im.package->size();
  }
  return session;
}

FlashlightController& ViewerSession::controller() { return *impl_->controller; }
const lf::LightGrid* ViewerSession::grid() const { return impl_->grid ? &*impl_->grid : nullptr; }
const lf::Camera& ViewerSession::view_camera() const { return impl_->camera; }
bool ViewerSession::is_loaded(int light) const {
  return impl_->package && impl_->package->is_loaded(light);
}
const lf::Image& ViewerSession::frame() const { return impl_->frame; }
const FrameReport& ViewerSession::report() const { return impl_->report; }

Expected<bool> ViewerSession::step() {
  Impl& im = *impl_;
  FrameReport& rep = im.report;
  ++rep.frame;
  im.take_tracker_pose();
  if (im.mode) {
    rep.ambient_t = im.controller->state().ambient_t;
    rep.layers = im.controller->state().layers;
    if (im.osc) {
      rep.osc_good = im.osc->good();
      rep.osc_malformed = im.osc->malformed();
    }
    const lf::VirtualLight light = im.next_light();
    rep.light = light;
    rep.pose_source = im.pose_source;
    const auto t0 = std::chrono::steady_clock::now();
    auto changed = im.step_mode(light);
    if (!changed) return changed.error();
    if (!*changed) return false;
    rep.render_ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    ++rep.rendered;
    rep.method = im.mode_name;
    if (!im.options.record.empty() &&
        (im.recorded.empty() || !same_pose(im.recorded.back(), light)))
      im.recorded.push_back(light);
    return true;
  }
  lf::Relighter* relighter = im.relighter();
  rep.preparing = im.preparing;
  rep.ambient_t = im.controller->state().ambient_t;
  rep.layers = im.controller->state().layers;
  // Images in memory now (some may have been dropped for the budget).
  rep.loaded =
      im.package && im.package->cache_budget() > 0
          ? int(im.package->cache_bytes() / std::max<uint64_t>(1, im.package->image_bytes()))
          : int(im.loaded_count);
  if (im.osc) {
    rep.osc_good = im.osc->good();
    rep.osc_malformed = im.osc->malformed();
  }
  {
    std::lock_guard<std::mutex> lock(im.mutex);
    rep.load_error = im.load_error;
  }
  if (!relighter) {  // the first method is still being fitted, or cannot be built
    rep.pose_source = im.pose_source;
    return false;
  }
  const lf::VirtualLight light = im.next_light();
  rep.light = light;
  rep.pose_source = im.pose_source;
  relighter->set_ambient_t(rep.ambient_t);
  // Loads matter only to a last frame that used stand-ins or waited for the ambient view.
  const bool filling_in = !rep.info.stand_ins.empty() || rep.info.ambient_pending;
  // Loads so far (not the images held: within a budget a load evicts one, and a frame with
  // stand-ins must be redrawn when the image it lacked arrives though the count stays).
  FrameKey key{light,      im.shown_method,      rep.ambient_t,
               rep.layers, int(im.loaded_count), im.package->ambient_loaded()};
  const auto now = std::chrono::steady_clock::now();
  const bool same = im.last_key && im.last_key->same(key, filling_in);
  if (same) {  // nothing new, unless a student's frame of a light now still for kStillMs
    const double still_ms = std::chrono::duration<double, std::milli>(now - im.last_move).count();
    if (!im.student_shown || (!im.final_frame && still_ms < ViewerOptions::kStillMs)) return false;
  }
  // neural, moving, its teacher slower than student_above_ms: the student renders this frame.
  const bool moved = im.last_key && !same_pose(im.last_key->light, light);
  if (moved) im.last_move = now;
  lf::Relighter* renderer = relighter;
  if (moved && !im.final_frame && im.shown_method == "neural" && im.options.student_above_ms >= 0 &&
      im.teacher_ms > im.options.student_above_ms && im.last_key &&
      im.last_key->method == im.shown_method)
    if (lf::Relighter* s = im.student_relighter()) {
      s->set_ambient_t(rep.ambient_t);
      renderer = s;
    }
  im.student_shown = renderer != relighter;

  const auto t0 = std::chrono::steady_clock::now();
  Expected<lf::FrameInfo> info = lf::FrameInfo{};
  if (rep.layers) {
    info = renderer->render_layers(light, &im.layers);
    if (info) im.frame = layers_mosaic(im.layers);
  } else {
    info = renderer->render(light, &im.frame);
  }
  if (!info) return info.error();
  rep.render_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  if (!im.student_shown) im.teacher_ms = rep.render_ms;
  im.final_frame = false;
  ++rep.rendered;
  rep.method = im.student_shown ? "neural-student" : im.shown_method;
  rep.stand_in_student = im.student_shown;
  rep.info = std::move(*info);
  if (!rep.info.stand_ins.empty()) ++rep.frames_with_stand_ins;
  rep.light_ids.clear();
  for (const lf::Weight& w : rep.info.weights)
    rep.light_ids.push_back(relighter->grid().sample(w.sample).id);
  im.last_key = key;
  {
    std::lock_guard<std::mutex> lock(im.mutex);
    // The loader reads what the light will need next: where its query is going, kAheadFrames
    // ahead at the speed it moved since the last frame (where it is, when still): about the
    // time a batch of 1920x1080 images takes to read.
    constexpr double kAheadFrames = 6.0;
    const glm::dvec3 now = rep.info.query.index_point;
    im.focus = im.last_query ? now + kAheadFrames * (now - *im.last_query) : now;
    im.last_query = now;
    ++im.focus_gen;
  }
  im.loader_cv.notify_all();
  if (!im.options.record.empty() && (im.recorded.empty() || !same_pose(im.recorded.back(), light)))
    im.recorded.push_back(light);
  return true;
}

void ViewerSession::set_wake(std::function<void()> wake) {
  {
    std::lock_guard<std::mutex> lock(impl_->mutex);
    impl_->wake = wake;
  }
  if (impl_->osc) impl_->osc->set_on_pose(std::move(wake));
}

void ViewerSession::wait_ready() {
  if (impl_->mode) return;
  impl_->relighter();         // starts the controller's method's fit if it has not started
  impl_->final_frame = true;  // and the next frame is neural's teacher, not its student
  Impl& im = *impl_;
  if (im.package && im.package->cache_budget() > 0 && im.loader.joinable()) {
    // The loader may live on (a package larger than the budget): until it has what the focus
    // needs, or has finished.
    std::unique_lock<std::mutex> lock(im.mutex);
    im.loader_cv.wait(
        lock, [&] { return im.loader_done || (im.loader_idle && im.idle_gen == im.focus_gen); });
  }
  if (im.package && im.package->cache_budget() == 0 && im.loader.joinable()) im.loader.join();
  if (im.pending.valid()) im.pending.wait();
}

void ViewerSession::stop_path() {
  Impl& im = *impl_;
  if (!im.path.empty() && im.report.rendered > 0) {  // the light stays where the path left it
    const lf::VirtualLight& l = im.report.light;
    im.controller->set_pose(l.position, l.direction, l.cone_half_angle_deg);
  }
  im.path.clear();
  im.pose_source = "mouse";
}

Status ViewerSession::finish() {
  if (impl_->options.record.empty()) return {};
  return lf::write_pose_path(impl_->options.record, impl_->recorded);
}

}  // namespace vlight::viewer
