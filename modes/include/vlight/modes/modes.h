// The geometry-based shadow modes (paper Sect. 5.1, 5.2, 5.4), each a producer of the layers S, M,
// K, A that the one compositor (Eq. 1) turns into I:
//   RV rigid      Ml = the measured real object's silhouette seen from the light (Embree),
//   RV non-rigid  Ml = Eq. 2 on the frame filmed by the light's camera,
//   VR            the projector's frame: light in its cone but for the virtual object's silhouette,
// with S and A the virtual world from the viewpoint Pv, and M the shadow image projected onto the
// world (Fig. 6). Shadows of the world's own (virtual) objects join the same Ml, so real and
// virtual shadows look alike. A world made only of planes needs no ray tracer.
//
// (DESIGN.md puts the modes in lightfield; they live here because the Embree renderer and the
// scene format live in capture, which depends on lightfield.)
#pragma once

#include <filesystem>
#include <memory>
#include <optional>
#include <vector>

#include "vlight/capture/scene.h"
#include "vlight/capture/synth.h"
#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/relighter.h"
#include "vlight/lightfield/shadow.h"

namespace vlight::modes {

// Eq. 2's breakpoints and M0 (the paper gives no values; these suit a frame normalised to 0..1
// with a bright screen), Eq. 1's t (the paper's 0.25), and Ml's size.
struct ShadowOptions {
  float t1 = 0.2f;
  float t2 = 0.4f;
  float m0 = 0.0f;  // also the darkness of a silhouette's shadow (RV rigid, virtual objects)
  double ambient_t = lightfield::kDefaultAmbientT;  // Eq. 1 (methods.h: every command's t)
  int shadow_size = 512;                            // Ml's pixels per side (RV rigid)
  Status check() const;                             // first invalid field, named as the CLI option
};

// A rigid object's pose: position (metres, rig frame) and rotation (Euler degrees, X then Y then
// Z, as the scene's boxes and meshes turn). CSV rows `px,py,pz,rx_deg,ry_deg,rz_deg`.
struct ObjectPose {
  glm::dvec3 position{0.0};
  glm::dvec3 rotation_deg{0.0};
  glm::dmat4 object_to_rig() const;
};
Expected<std::vector<ObjectPose>> read_object_poses(const std::filesystem::path& file);
Expected<std::vector<ObjectPose>> parse_object_poses(const std::string& text,
                                                     const std::string& file);

// The virtual world seen from Pv (the scene's camera): its G-buffer cached once; S lit by the
// virtual light (with its cone), A under ambient light of `ambient_level`.
class World {
 public:
  // `ray_traced`: Embree even when the world is all planes (for comparing the two paths).
  static Expected<World> create(const capture::Scene& scene, double ambient_level,
                                bool ray_traced = false);
  World(World&&) noexcept;
  World& operator=(World&&) noexcept;
  ~World();

  const lightfield::Camera& viewpoint() const;
  bool planes_only() const;  // the homography path: no ray tracer
  const lightfield::WorldPoints& points() const;
  const lightfield::Image& ambient() const;
  lightfield::Image shade(const lightfield::VirtualLight& light) const;           // S, unshadowed
  void shade(const lightfield::VirtualLight& light, lightfield::Image* S) const;  // reusing S
  // Rows [y0, y1) of S into `S` (the whole image's base pointer): serial, allocates nothing.
  void shade_rows(const lightfield::VirtualLight& light, int y0, int y1, float* S) const;
  // The world's objects (not its planes: the ground and walls receive, they do not cast) as
  // occluders seen from the light's camera: Ml's depth for the virtual shadows.
  lightfield::ShadowImage occluders(const lightfield::Camera& light_camera, float m0) const;

 private:
  struct Impl;
  explicit World(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// A measured real object (OBJ, metres after `scale`): its silhouette from the light at a pose.
class RealObject {
 public:
  static Expected<RealObject> load(const std::filesystem::path& obj, double scale = 1.0);
  RealObject(RealObject&&) noexcept;
  RealObject& operator=(RealObject&&) noexcept;
  ~RealObject();
  // Distance from the camera's centre to the posed object per pixel (+inf: it misses).
  void depth(const lightfield::Camera& camera, const ObjectPose& pose,
             std::vector<float>* depth) const;

 private:
  explicit RealObject(std::unique_ptr<capture::SynthRenderer> r);
  std::unique_ptr<capture::SynthRenderer> renderer_;
};

// The compositor's layers for one frame: S from the world lit by `light`, K its cone at each
// world point, M = Ml projected (Fig. 6), A the ambient view; I by Eq. 1 with `ambient_t`.
lightfield::FrameLayers compose(const World& world, const lightfield::VirtualLight& light,
                                const lightfield::ShadowImage& Ml, double ambient_t);
// The same into `out`, reusing its buffers (the per-frame path: nothing allocated after the first).
void compose(const World& world, const lightfield::VirtualLight& light,
             const lightfield::ShadowImage& Ml, double ambient_t, lightfield::FrameLayers* out);

// RV rigid: the real object's silhouette from the light (factor m0), joined by the world's own
// objects. The light's camera is light_camera(light, shadow_size).
lightfield::ShadowImage rigid_shadow(const World& world, const RealObject& object,
                                     const ObjectPose& pose, const lightfield::VirtualLight& light,
                                     const ShadowOptions& options);

// RV non-rigid: Eq. 2 on the frame filmed from the light (the camera's intrinsics `camera`, posed
// at the light), joined by the world's own objects. The frame is display-referred, 0..1.
lightfield::ShadowImage filmed_shadow(const World& world, const lightfield::Camera& camera,
                                      const lightfield::VirtualLight& light,
                                      const lightfield::Image& frame, const ShadowOptions& options);

// The camera `intrinsics` placed at the light, looking along its direction (as light_camera).
lightfield::Camera posed_camera(const lightfield::Camera& intrinsics,
                                const lightfield::VirtualLight& light);

// A camera's intrinsics from JSON {"width", "height", and "fov_y_deg" or "fx", "fy" (and
// optionally "cx", "cy")}: the light's camera in RV non-rigid, the projector in VR.
Expected<lightfield::Camera> parse_intrinsics(const std::string& json_text,
                                              const std::string& file);
Expected<lightfield::Camera> read_intrinsics(const std::filesystem::path& file);

// The frames filmed from the light (RV non-rigid): a folder of images (in name order), a video
// file, or a camera device ("0", "1", ...) through OpenCV's VideoCapture. Frames are
// display-referred RGB in 0..1, of the intrinsics' size.
class FrameSource {
 public:
  static Expected<FrameSource> open(const std::string& spec, int width, int height);
  FrameSource(FrameSource&&) noexcept;
  FrameSource& operator=(FrameSource&&) noexcept;
  ~FrameSource();
  // The next frame; false at the end (a folder or file) — a device never ends. Errors name the
  // frame.
  Expected<bool> next(lightfield::Image* frame);
  int count() const;  // frames in a folder; -1 for video and devices

 private:
  struct Impl;
  explicit FrameSource(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// A projector (the VR mode's virtual light): its intrinsics, pose and cone, from JSON
// {"width", "height", "fov_y_deg" | "fx","fy","cx","cy", "position", "direction", "cone_deg"}.
struct Projector {
  lightfield::Camera camera;  // posed
  lightfield::VirtualLight light;
};
Expected<Projector> read_projector(const std::filesystem::path& file);
Expected<Projector> parse_projector(const std::string& json_text, const std::string& file);

// VR: the projector's frame, in its own pixels: white within its cone (the spot profile) except
// the virtual object's silhouette (0), its edge softened over `soft_edge_px` pixels (0 = hard).
lightfield::Image projector_frame(const Projector& projector, const RealObject& virtual_object,
                                  const ObjectPose& pose, double soft_edge_px);

// VR simulated: the room (a world) lit by that frame, seen from Pv: S = the room under the
// projector's light, M = the frame projected onto the room.
lightfield::FrameLayers simulate_projection(const World& room, const Projector& projector,
                                            const lightfield::Image& frame, double ambient_t);
void simulate_projection(const World& room, const Projector& projector,
                         const lightfield::Image& frame, double ambient_t,
                         lightfield::FrameLayers* out);  // reusing out's buffers

}  // namespace vlight::modes
