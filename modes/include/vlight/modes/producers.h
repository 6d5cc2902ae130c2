// The geometry-based modes' producers (lightfield/frame.h's one interface, run by the one
// FrameDriver like every method): the layers S, M, K, A of Eq. 1 for
//   WorldFrame      a world seen from Pv and lit by the light: RV rigid, RV filmed, VR's room;
//   ProjectorFrame  VR's projector frame in its own pixels: white light through its cone but for
//                   the virtual object's silhouette.
// The runner (runner.h) owns one of each that its mode needs; compose(), simulate_projection()
// and projector_frame() (modes.h) are the same producers for a single frame.
#pragma once

#include <vector>

#include "vlight/lightfield/frame.h"
#include "vlight/modes/modes.h"

namespace vlight::modes {

// S = the world lit by the light, unshadowed (its cone comes in as K); K = the light's cone at
// each world point, or a projector's frustum; M = the shadow image Ml projected onto the world
// (Fig. 6), 1 without one; A = the world's ambient view.
class WorldFrame final : public lightfield::FrameProducer {
 public:
  explicit WorldFrame(const World& world) : world_(world) {}
  // Ml for the frames that follow; the caller keeps it alive and unchanged until they are
  // rendered. Null: no shadow (M = 1).
  void set_shadow(const lightfield::ShadowImage* Ml) { Ml_ = Ml; }
  // K from a projector's frustum (VR's room) instead of the light's cone; null: the cone.
  // Kept alive by the caller.
  void set_frustum(const lightfield::Camera* projector) { frustum_ = projector; }

  Status prepare(const lightfield::VirtualLight& light, lightfield::FrameInfo* info) override;
  void fill_masks(int y0, int y1, float* M, float* K) const override;
  void fill_rows(int y0, int y1, float* S) const override;

 private:
  const World& world_;
  const lightfield::ShadowImage* Ml_ = nullptr;
  const lightfield::Camera* frustum_ = nullptr;
  lightfield::VirtualLight light_;
};

// VR: S = white, K = the projector's cone profile along each of its pixel rays, M = 0 on the
// virtual object's silhouette (its edge softened over soft_edge_px pixels, a tent of two box
// passes), 1 elsewhere. Rendered with t = 0 (a projector adds no ambient light).
class ProjectorFrame final : public lightfield::FrameProducer {
 public:
  ProjectorFrame(const RealObject& virtual_object, double soft_edge_px)
      : object_(virtual_object), soft_edge_px_(soft_edge_px) {}
  // The projector (posed: its camera and light) and the object's pose for the frames that
  // follow; the light given to prepare() is the projector's own.
  void set_projector(const Projector& posed) { projector_ = posed; }
  void set_pose(const ObjectPose& pose) { pose_ = pose; }

  Status prepare(const lightfield::VirtualLight& light, lightfield::FrameInfo* info) override;
  void fill_masks(int y0, int y1, float* M, float* K) const override;
  void fill_rows(int y0, int y1, float* S) const override;
  size_t bytes_held() const override;

 private:
  const RealObject& object_;
  double soft_edge_px_ = 0.0;
  Projector projector_;
  ObjectPose pose_;
  lightfield::VirtualLight light_;
  std::vector<float> depth_, lit_, blur_;  // this frame: the object's depth, M, a blur pass
};

// VR's room: Ml = the projector's frame itself, its luma as the light it lets through (no depth
// test: it is light, not an occluder), reusing Ml's buffers.
void frame_as_light(const Projector& projector, const lightfield::Image& frame,
                    lightfield::ShadowImage* Ml);

}  // namespace vlight::modes
