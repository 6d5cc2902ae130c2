#include "vlight/modes/runner.h"

#include <algorithm>
#include <cmath>

#include "vlight/lightfield/spot.h"
#include "vlight/modes/producers.h"

namespace vlight::modes {
namespace lf = vlight::lightfield;

const char* to_string(Mode mode) {
  switch (mode) {
    case Mode::kRvRigid:
      return "rv rigid";
    case Mode::kRvFilmed:
      return "rv filmed";
    case Mode::kVr:
      return "vr";
  }
  return "?";
}

Status ModeOptions::check() const {
  if (Status s = shadow.check(); !s) return s;
  if ((mode == Mode::kRvRigid || mode == Mode::kVr) && model.empty())
    return Error{"--model: the object's mesh (OBJ) is required"};
  if (mode == Mode::kRvFilmed && (camera.empty() || intrinsics.empty()))
    return Error{"--camera: give the filmed frames and the light camera's --intrinsics CAM.json"};
  if (mode == Mode::kVr && projector.empty())
    return Error{"--projector: the projector (JSON) is required"};
  if (!(model_scale >= 1e-9 && model_scale <= 1e9))
    return Error{"--model-scale: must be in [1e-9, 1e9]"};
  if (!(soft_edge_px >= 0 && soft_edge_px <= 512))
    return Error{"--soft-edge: must be in [0, 512] pixels"};
  if (!(ambient_level < 1e6) || (ambient_level < 0 && ambient_level != -1.0))
    return Error{"--ambient-level: must be in [0, 1e6)"};
  return {};
}

struct ModeRunner::Impl {
  ModeOptions options;
  capture::Scene scene;
  std::optional<World> world;
  std::optional<RealObject> object;
  std::optional<FrameSource> frames;
  lf::Camera intrinsics;  // rv filmed: the light camera's; vr: the projector's
  std::optional<Projector> projector;
  Projector posed;  // vr: the projector at this frame's light
  std::vector<ObjectPose> poses;
  size_t next_pose = 0;
  ObjectPose pose;
  lf::Image filmed, projected;
  lf::FrameLayers layers;
  // The frame's producers (producers.h) and the one driver that runs them.
  std::optional<WorldFrame> world_frame;          // rv; vr's room
  std::optional<ProjectorFrame> projector_frame;  // vr
  lf::ShadowImage Ml;                             // this frame's shadow image (rv), light (vr room)
  lf::FrameDriver driver;
  std::vector<char> in_cone;  // vr: the projector pixels inside its inner cone
  lf::VirtualLight cone_of;   // the light in_cone was computed for

  // VR: the share of the projector's pixels inside its inner cone that the frame leaves dark.
  void dark_in_cone(ModeFrame* info) {
    const Projector& pr = posed;
    const lf::Image& f = projected;
    if (in_cone.size() != size_t(f.width) * f.height ||
        cone_of.cone_half_angle_deg != pr.light.cone_half_angle_deg ||
        cone_of.falloff != pr.light.falloff) {
      // The cone in the projector's own frame does not move with its pose: computed once.
      const lf::SpotProfile spot = lf::SpotProfile::from(pr.light);
      in_cone.assign(size_t(f.width) * f.height, 0);
      for (int y = 0; y < f.height; ++y)
        for (int x = 0; x < f.width; ++x) {
          const glm::dvec3 d = pr.camera.ray_direction_rig(x + 0.5, y + 0.5);
          in_cone[size_t(y) * f.width + x] = spot.omni || glm::dot(spot.axis, d) >= spot.cos_inner;
        }
      cone_of = pr.light;
    }
    int64_t inside = 0, dark = 0;
    for (size_t p = 0; p < in_cone.size(); ++p)
      if (in_cone[p]) ++inside, dark += f.pixels[3 * p] < 0.5f;
    info->shadow_fraction = inside > 0 ? double(dark) / double(inside) : 0.0;
    info->pixels_counted = inside;
  }

  // RV: the share of the view's world points with M < 0.5.
  void shadow_share(ModeFrame* info) const {
    const lf::WorldPoints& pts = world->points();
    const std::vector<float>& M = layers.M.pixels;
    int64_t n = 0, in = 0;
    for (size_t p = 0; p < M.size(); ++p)
      if (pts.valid[p]) ++n, in += M[p] < 0.5f;
    info->shadow_fraction = n ? double(in) / double(n) : 0.0;
    info->pixels_counted = n;
  }
};

ModeRunner::ModeRunner() : impl_(std::make_unique<Impl>()) {}
ModeRunner::~ModeRunner() = default;

Expected<std::unique_ptr<ModeRunner>> ModeRunner::open(const ModeOptions& options) {
  if (Status s = options.check(); !s) return s.error();
  std::unique_ptr<ModeRunner> runner(new ModeRunner());
  Impl& im = *runner->impl_;
  im.options = options;
  auto scene = options.world.empty() ? Expected<capture::Scene>(capture::sample_scene())
                                     : capture::load_scene(options.world);
  if (!scene) return scene.error();
  im.scene = std::move(*scene);
  im.poses = options.poses;
  im.pose.position = im.scene.object_center;
  if (options.mode == Mode::kRvFilmed) {
    auto cam = read_intrinsics(options.intrinsics);
    if (!cam) return cam.error();
    im.intrinsics = *cam;
    auto frames = FrameSource::open(options.camera, cam->width, cam->height);
    if (!frames) return frames.error();
    im.frames.emplace(std::move(*frames));
  } else {
    if (options.mode == Mode::kVr) {
      auto pr = read_projector(options.projector);
      if (!pr) return pr.error();
      im.projector = *pr;
      im.intrinsics = pr->camera;
      im.posed = *pr;
    }
    auto object = RealObject::load(options.model, options.model_scale);
    if (!object) return object.error();
    im.object.emplace(std::move(*object));
  }
  if (options.mode != Mode::kVr || options.room) {
    const double level =
        options.ambient_level >= 0 ? options.ambient_level : im.scene.ambient_level;
    auto world = World::create(im.scene, level);
    if (!world) return world.error();
    im.world.emplace(std::move(*world));
    im.world_frame.emplace(*im.world);
    im.world_frame->set_shadow(&im.Ml);
  }
  if (im.object && options.mode == Mode::kVr)
    im.projector_frame.emplace(*im.object, options.soft_edge_px);
  return runner;
}

Mode ModeRunner::mode() const { return impl_->options.mode; }
const capture::Scene& ModeRunner::scene() const { return impl_->scene; }
const World& ModeRunner::world() const { return *impl_->world; }
const lf::Camera& ModeRunner::frame_camera() const {
  return impl_->options.mode == Mode::kVr ? impl_->projector->camera : impl_->world->viewpoint();
}
const Projector* ModeRunner::projector() const {
  return impl_->projector ? &*impl_->projector : nullptr;
}

int ModeRunner::frame_count() const {
  if (impl_->frames) return impl_->frames->count();
  return std::max<int>(1, int(impl_->poses.size()));
}

const ObjectPose& ModeRunner::advance_pose() {
  Impl& im = *impl_;
  if (!im.poses.empty()) im.pose = im.poses[im.next_pose++ % im.poses.size()];
  return im.pose;
}

void ModeRunner::set_object_pose(const ObjectPose& pose) {
  impl_->poses.clear();
  impl_->pose = pose;
}

void ModeRunner::set_ambient_t(double t) {
  impl_->options.shadow.ambient_t = std::isfinite(t) ? std::clamp(t, 0.0, 1.0) : 0.0;
}

Expected<bool> ModeRunner::step(const lf::VirtualLight& light, ModeFrame* info, bool room) {
  Impl& im = *impl_;
  const ShadowOptions& so = im.options.shadow;
  *info = ModeFrame{};
  info->object_pose = im.pose;
  if (im.options.mode == Mode::kVr) {
    im.posed.light = im.projector->light;
    im.posed.light.position = light.position;
    im.posed.light.direction = light.direction;
    im.posed.camera = posed_camera(im.intrinsics, im.posed.light);
    im.projector_frame->set_projector(im.posed);
    im.projector_frame->set_pose(im.pose);
    auto f = im.driver.render(*im.projector_frame, im.posed.light, 0.0, &im.projected);
    if (!f) return f.error();
    im.dark_in_cone(info);
    if (room) {
      if (!im.world) return Error{"vr: the room was not loaded (ModeOptions::room)"};
      frame_as_light(im.posed, im.projected, &im.Ml);
      im.world_frame->set_frustum(&im.posed.camera);
      auto r = im.driver.render_layers(*im.world_frame, im.posed.light, so.ambient_t, &im.layers);
      if (!r) return r.error();
    }
    return true;
  }
  if (im.frames) {
    auto more = im.frames->next(&im.filmed);
    if (!more) return more.error();
    if (!*more && !(im.options.hold_last_frame && !im.filmed.pixels.empty())) return false;
    if (im.filmed.pixels.empty()) return Error{im.options.camera + ": no frame"};
    info->dark_fraction = lf::dark_fraction(im.filmed, so.t1);
    im.Ml = filmed_shadow(*im.world, im.intrinsics, light, im.filmed, so);
  } else {
    im.Ml = rigid_shadow(*im.world, *im.object, im.pose, light, so);
  }
  auto f = im.driver.render_layers(*im.world_frame, light, so.ambient_t, &im.layers);
  if (!f) return f.error();
  im.shadow_share(info);
  return true;
}

const lf::Image& ModeRunner::frame() const {
  return impl_->options.mode == Mode::kVr ? impl_->projected : impl_->layers.I;
}
const lf::FrameLayers& ModeRunner::layers() const { return impl_->layers; }

}  // namespace vlight::modes
