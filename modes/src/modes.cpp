#include "vlight/modes/modes.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <nlohmann/json.hpp>

#include "vlight/lightfield/detail/json_reader.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/limits.h"
#include "vlight/lightfield/pose_path.h"
#include "vlight/modes/producers.h"

namespace vlight::modes {
namespace lf = vlight::lightfield;

Status ShadowOptions::check() const {
  if (!(t1 >= 0 && t1 < t2 && t2 <= 1)) return Error{"--t1/--t2: need 0 <= t1 < t2 <= 1"};
  if (!(m0 >= 0 && m0 <= 1)) return Error{"--m0: must be in [0, 1]"};
  if (!(ambient_t >= 0 && ambient_t <= 1)) return Error{"--ambient: t must be in [0, 1]"};
  if (shadow_size < 16 || shadow_size > 8192) return Error{"--shadow-size: must be in 16..8192"};
  return {};
}

glm::dmat4 ObjectPose::object_to_rig() const {
  const glm::dmat3 r = capture::rotation_xyz_deg(rotation_deg);
  glm::dmat4 m(r);
  m[3] = glm::dvec4(position, 1.0);
  return m;
}

Expected<std::vector<ObjectPose>> parse_object_poses(const std::string& text,
                                                     const std::string& file) {
  static const char* kNames[] = {"px", "py", "pz", "rx_deg", "ry_deg", "rz_deg"};
  std::vector<ObjectPose> poses;
  bool first_content = true;
  Status status = lf::for_each_csv_row(
      text, [&](int line_no, const std::vector<std::string>& fields) -> Status {
        const std::string where = file + ":" + std::to_string(line_no);
        if (first_content) {  // a header: a first line that starts with a letter (px,py,...)
          first_content = false;
          const size_t k = fields[0].find_first_not_of(" \t");
          if (k != std::string::npos && std::isalpha(static_cast<unsigned char>(fields[0][k])) &&
              fields[0].compare(k, 3, "nan") != 0 && fields[0].compare(k, 3, "inf") != 0)
            return {};
        }
        if (fields.size() != 6)
          return Error{where + ": expected 6 fields (px,py,pz,rx_deg,ry_deg,rz_deg), got " +
                       std::to_string(fields.size())};
        double v[6];
        for (int i = 0; i < 6; ++i) {
          const char* s = fields[i].c_str();
          char* end = nullptr;
          v[i] = std::strtod(s, &end);
          while (end && (*end == ' ' || *end == '\t')) ++end;
          if (end == s || *end != '\0' || !std::isfinite(v[i]) ||
              std::abs(v[i]) > vlight::kMaxCoordinateM)
            return Error{where + ": " + kNames[i] + ": not a finite number within 1e6 ('" +
                         fields[i] + "')"};
        }
        poses.push_back({{v[0], v[1], v[2]}, {v[3], v[4], v[5]}});
        if (poses.size() > size_t(vlight::kMaxPathRows))
          return Error{file + ": more than " + std::to_string(vlight::kMaxPathRows) + " poses"};
        return {};
      });
  if (!status) return status.error();
  if (poses.empty()) return Error{file + ": no poses"};
  return poses;
}

Expected<std::vector<ObjectPose>> read_object_poses(const std::filesystem::path& file) {
  auto text = lf::read_text_file(file, vlight::kMaxPathBytes);
  if (!text) return text.error();
  return parse_object_poses(*text, file.string());
}

// ---------------------------------------------------------------------------------------------
// World

struct World::Impl {
  std::optional<capture::SynthRenderer> view;     // the whole world from Pv
  std::optional<capture::SynthRenderer> objects;  // its non-plane shapes: the virtual occluders
  lf::WorldPoints points;
  lf::Image ambient;
};

World::World(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
World::World(World&&) noexcept = default;
World& World::operator=(World&&) noexcept = default;
World::~World() = default;

Expected<World> World::create(const capture::Scene& scene, double ambient_level, bool ray_traced) {
  if (!(ambient_level >= 0) || !std::isfinite(ambient_level))
    return Error{"ambient: the ambient level must be finite and >= 0"};
  auto impl = std::make_unique<Impl>();
  const bool planes = capture::SynthRenderer::planes_only(scene) && !ray_traced;
  auto view = capture::SynthRenderer::create(
      scene, planes ? capture::Geometry::kPlanesOnly : capture::Geometry::kRayTraced);
  if (!view) return view.error();
  impl->view.emplace(std::move(*view));
  capture::Scene casters = scene;
  casters.shapes.clear();
  for (const auto& s : scene.shapes)
    if (s.kind != capture::Shape::Kind::kPlane) casters.shapes.push_back(s);
  if (!casters.shapes.empty()) {
    casters.camera = lf::Camera::from_fov(1, 1, 10.0);  // only traced from the light
    casters.samples_per_pixel = 1;
    auto objects = capture::SynthRenderer::create(casters);
    if (!objects) return objects.error();
    impl->objects.emplace(std::move(*objects));
  }
  impl->points = impl->view->world_points();
  impl->ambient = impl->view->render_ambient(ambient_level);
  return World(std::move(impl));
}

const lf::Camera& World::viewpoint() const { return impl_->view->camera(); }
bool World::planes_only() const {
  return impl_->view->geometry() == capture::Geometry::kPlanesOnly;
}
const lf::WorldPoints& World::points() const { return impl_->points; }
const lf::Image& World::ambient() const { return impl_->ambient; }

lf::Image World::shade(const lf::VirtualLight& light) const {
  lf::Image S;
  shade(light, &S);
  return S;
}

void World::shade(const lf::VirtualLight& light, lf::Image* S) const {
  lf::VirtualLight omni = light;  // the cone comes in as K
  omni.cone_half_angle_deg.reset();
  impl_->view->render(omni, /*shadows=*/false, S);
}

void World::shade_rows(const lf::VirtualLight& light, int y0, int y1, float* S) const {
  lf::VirtualLight omni = light;  // the cone comes in as K
  omni.cone_half_angle_deg.reset();
  impl_->view->render_rows(omni, /*shadows=*/false, y0, y1, S);
}

lf::ShadowImage World::occluders(const lf::Camera& light_camera, float m0) const {
  if (!impl_->objects) return lf::ShadowImage::lit(light_camera);
  std::vector<float> depth;
  impl_->objects->trace_depth(light_camera, &depth);
  return lf::ShadowImage::from_depth(light_camera, depth, m0);
}

// ---------------------------------------------------------------------------------------------
// Real objects

RealObject::RealObject(std::unique_ptr<capture::SynthRenderer> r) : renderer_(std::move(r)) {}
RealObject::RealObject(RealObject&&) noexcept = default;
RealObject& RealObject::operator=(RealObject&&) noexcept = default;
RealObject::~RealObject() = default;

Expected<RealObject> RealObject::load(const std::filesystem::path& obj, double scale) {
  if (!(scale > 0) || !std::isfinite(scale)) return Error{obj.string() + ": scale: must be > 0"};
  std::error_code ec;
  if (!std::filesystem::is_regular_file(obj, ec))
    return Error{obj.string() + ": no such mesh file"};
  capture::Scene s;
  s.camera = lf::Camera::from_fov(1, 1, 10.0);
  s.materials.push_back({});
  capture::Shape shape;
  shape.kind = capture::Shape::Kind::kMesh;
  shape.file = obj;
  shape.scale = scale;
  s.shapes.push_back(shape);
  s.source = obj;
  auto r = capture::SynthRenderer::create(s);
  if (!r) return r.error();  // names the file
  return RealObject(std::make_unique<capture::SynthRenderer>(std::move(*r)));
}

void RealObject::depth(const lf::Camera& camera, const ObjectPose& pose,
                       std::vector<float>* depth) const {
  renderer_->trace_depth(camera, depth, glm::inverse(pose.object_to_rig()));
}

// ---------------------------------------------------------------------------------------------
// Layers

lf::FrameLayers compose(const World& world, const lf::VirtualLight& light,
                        const lf::ShadowImage& Ml, double ambient_t) {
  lf::FrameLayers L;
  compose(world, light, Ml, ambient_t, &L);
  return L;
}

void compose(const World& world, const lf::VirtualLight& light, const lf::ShadowImage& Ml,
             double ambient_t, lf::FrameLayers* out) {
  WorldFrame frame(world);
  frame.set_shadow(&Ml);
  thread_local lf::FrameDriver driver;  // its mask rows reused from frame to frame
  (void)driver.render_layers(frame, light, ambient_t, out);  // a world frame cannot fail
}

lf::ShadowImage rigid_shadow(const World& world, const RealObject& object, const ObjectPose& pose,
                             const lf::VirtualLight& light, const ShadowOptions& o) {
  const lf::Camera cam = lf::light_camera(light, o.shadow_size);
  std::vector<float> depth;
  object.depth(cam, pose, &depth);
  lf::ShadowImage Ml = lf::ShadowImage::from_depth(cam, depth, o.m0);
  Ml.join(world.occluders(cam, o.m0));
  return Ml;
}

lf::Camera posed_camera(const lf::Camera& intrinsics, const lf::VirtualLight& light) {
  lf::Camera c = intrinsics;
  c.rig_to_camera = lf::light_camera(light, 2).rig_to_camera;
  return c;
}

lf::ShadowImage filmed_shadow(const World& world, const lf::Camera& camera,
                              const lf::VirtualLight& light, const lf::Image& frame,
                              const ShadowOptions& o) {
  const lf::Camera cam = posed_camera(camera, light);
  lf::ShadowImage Ml = lf::shadow_from_frame(cam, frame, o.t1, o.t2, o.m0);
  Ml.join(world.occluders(cam, o.m0));
  return Ml;
}

// ---------------------------------------------------------------------------------------------
// VR: the projector

namespace {

using lf::detail::JsonReader;
using nlohmann::json;

Expected<lf::Camera> intrinsics_from(const JsonReader& r, const json& doc) {
  double w = 0, h = 0;
  if (Status s = r.number(doc, "width", "", &w); !s) return s.error();
  if (Status s = r.number(doc, "height", "", &h); !s) return s.error();
  if (!(w >= 1 && h >= 1 && w <= vlight::kMaxImageDimension && h <= vlight::kMaxImageDimension &&
        w * h <= double(vlight::kMaxImagePixels)) ||
      w != std::floor(w) || h != std::floor(h))
    return r.error("width", "width and height must be whole numbers within the image limits");
  lf::Camera c;
  if (doc.contains("fov_y_deg")) {
    double fov = 0;
    if (Status s = r.number(doc, "fov_y_deg", "", &fov); !s) return s.error();
    if (!(fov > 0 && fov < 179)) return r.error("fov_y_deg", "must be in (0, 179)");
    return lf::Camera::from_fov(int(w), int(h), fov);
  }
  c.width = int(w);
  c.height = int(h);
  if (Status s = r.number(doc, "fx", "", &c.fx); !s) return s.error();
  if (Status s = r.number(doc, "fy", "", &c.fy); !s) return s.error();
  c.cx = 0.5 * w;
  c.cy = 0.5 * h;
  if (Status s = r.number(doc, "cx", "", &c.cx, false); !s) return s.error();
  if (Status s = r.number(doc, "cy", "", &c.cy, false); !s) return s.error();
  if (!(c.fx > 0 && c.fy > 0)) return r.error("fx", "focal lengths must be > 0");
  return c;
}

}  // namespace

Expected<lf::Camera> parse_intrinsics(const std::string& text, const std::string& file) {
  const JsonReader r(file);
  auto doc = r.parse(text);
  if (!doc) return doc.error();
  return intrinsics_from(r, *doc);
}

Expected<lf::Camera> read_intrinsics(const std::filesystem::path& file) {
  auto text = lf::read_text_file(file, 1 << 20);
  if (!text) return text.error();
  return parse_intrinsics(*text, file.string());
}

Expected<Projector> parse_projector(const std::string& text, const std::string& file) {
  const JsonReader r(file);
  auto doc = r.parse(text);
  if (!doc) return doc.error();
  auto c = intrinsics_from(r, *doc);
  if (!c) return c.error();
  Projector p;
  if (Status s =
          r.vec3(*doc, "position", "", &p.light.position, true, false, vlight::kMaxCoordinateM);
      !s)
    return s.error();
  if (Status s = r.vec3(*doc, "direction", "", &p.light.direction); !s) return s.error();
  const glm::dvec3 d = p.light.direction;
  const double big = std::max({std::abs(d.x), std::abs(d.y), std::abs(d.z)});
  if (!(big > 0)) return r.error("direction", "zero-length direction");
  p.light.direction = glm::normalize(d / big);
  if (doc->contains("cone_deg")) {
    double cone = 0;
    if (Status s = r.number(*doc, "cone_deg", "", &cone); !s) return s.error();
    if (!(cone > 0 && cone < 90)) return r.error("cone_deg", "must be in (0, 90) degrees");
    p.light.cone_half_angle_deg = cone;
  } else {  // the cone the frame covers: half its diagonal field of view
    const double half_diag = std::hypot(0.5 * c->width / c->fx, 0.5 * c->height / c->fy);
    p.light.cone_half_angle_deg = std::min(89.0, std::atan(half_diag) * 180.0 / M_PI);
  }
  p.light.falloff = 0.1;
  p.camera = posed_camera(*c, p.light);
  return p;
}

Expected<Projector> read_projector(const std::filesystem::path& file) {
  auto text = lf::read_text_file(file, 1 << 20);
  if (!text) return text.error();
  return parse_projector(*text, file.string());
}

lf::Image projector_frame(const Projector& pr, const RealObject& object, const ObjectPose& pose,
                          double soft_edge_px) {
  ProjectorFrame frame(object, soft_edge_px);
  frame.set_projector(pr);
  frame.set_pose(pose);
  lf::Image out;
  lf::FrameDriver driver;
  (void)driver.render(frame, pr.light, 0.0, &out);  // a projector frame cannot fail
  return out;
}

lf::FrameLayers simulate_projection(const World& room, const Projector& pr, const lf::Image& frame,
                                    double ambient_t) {
  lf::FrameLayers L;
  simulate_projection(room, pr, frame, ambient_t, &L);
  return L;
}

void simulate_projection(const World& room, const Projector& pr, const lf::Image& frame,
                         double ambient_t, lf::FrameLayers* out) {
  thread_local lf::ShadowImage Ml;  // reused from frame to frame
  frame_as_light(pr, frame, &Ml);
  WorldFrame room_frame(room);
  room_frame.set_shadow(&Ml);
  room_frame.set_frustum(&pr.camera);
  thread_local lf::FrameDriver driver;
  (void)driver.render_layers(room_frame, pr.light, ambient_t, out);  // cannot fail
}

}  // namespace vlight::modes
