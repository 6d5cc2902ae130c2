// The modes runner: one workflow for the geometry-based modes, used by `vlight rv`, `vlight vr`
// and `vlight view --mode rv|vr` alike (as COLMAP's controllers serve its command line and its
// GUI). It loads the world, the object, the filmed frames or the projector once, then makes
// each frame's layers and the numbers reported about it, each defined here once.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "vlight/modes/modes.h"

namespace vlight::modes {

enum class Mode {
  kRvRigid,   // a measured real object's silhouette from the light (its mesh and poses)
  kRvFilmed,  // Eq. 2 on the frames filmed from the light
  kVr,        // the projector's frame: a virtual object's silhouette cast into the room
};
const char* to_string(Mode mode);  // "rv rigid", "rv filmed", "vr"

struct ModeOptions {
  Mode mode = Mode::kRvRigid;
  std::filesystem::path world;  // rv: the virtual world; vr: the room; empty = the sample scene
  double ambient_level = -1.0;  // < 0: the world's ambient_level
  std::filesystem::path model;  // rv rigid: the real object; vr: the virtual object (OBJ)
  double model_scale = 1.0;
  std::vector<ObjectPose> poses;     // one per frame, cycling; empty = at the world's object centre
  std::string camera;                // rv filmed: a folder, a video file or a device ("0", ...)
  std::filesystem::path intrinsics;  // rv filmed: the light camera's intrinsics (JSON)
  std::filesystem::path projector;   // vr: the projector (JSON)
  double soft_edge_px = 0.0;         // vr: the silhouette's soft edge
  bool room = false;                 // vr: also build the room the frame lights (simulate)
  // rv filmed: when the frames end, go on with the last one (the viewer) instead of ending.
  bool hold_last_frame = false;
  ShadowOptions shadow;  // Eq. 2, Eq. 1's t, Ml's size
  Status check() const;  // first invalid field, named as the CLI option
};

// What is reported about one frame, the same numbers for every front end.
struct ModeFrame {
  ObjectPose object_pose;
  // The share of the frame in shadow. RV: of the view's pixels that see the world, those with
  // M < 0.5. VR: of the projector's pixels inside its cone (where the spot is fully on), those
  // the frame leaves dark (< 0.5).
  double shadow_fraction = 0.0;
  int64_t pixels_counted = 0;  // the pixels that share is of
  // RV filmed: the filmed frame's share darker than t1 (the bright-screen check of Eq. 2).
  std::optional<double> dark_fraction;
};

class ModeRunner {
 public:
  // Loads the world, the object and the filmed frames or the projector. Errors name the file.
  static Expected<std::unique_ptr<ModeRunner>> open(const ModeOptions& options);
  ~ModeRunner();

  Mode mode() const;
  const capture::Scene& scene() const;  // the world's (or room's) scene
  const World& world() const;
  // The frame's camera: the world's viewpoint (rv), the projector's (vr).
  const lightfield::Camera& frame_camera() const;
  const Projector* projector() const;  // vr only, else null
  // Frames in a run: the poses (at least 1); rv filmed: the folder's frames, -1 for a video or
  // a device (until it ends).
  int frame_count() const;

  // The object's next pose, cycling its list (rv rigid, vr); the pose step() uses.
  const ObjectPose& advance_pose();
  // A pose from outside (a tracker): replaces the list, holds until the next one.
  void set_object_pose(const ObjectPose& pose);
  void set_ambient_t(double t);  // Eq. 1's t for the frames that follow, clamped to [0, 1]

  // One frame lit by `light` (vr: the projector posed at the light, with its own cone and
  // intrinsics). RV filmed reads the next filmed frame: false when they have ended
  // (unless ModeOptions::hold_last_frame: then the last one stands). vr with
  // `room`: also the room lit by the frame (layers()). The layers' buffers are reused from frame
  // to frame; RV's shadow image Ml is traced anew each frame (rigid_shadow, filmed_shadow).
  Expected<bool> step(const lightfield::VirtualLight& light, ModeFrame* info, bool room = false);

  // RV: I; VR: the projector's frame, in its own pixels.
  const lightfield::Image& frame() const;
  // RV: S, M, K, A and I; VR after a step with `room`: the room's layers.
  const lightfield::FrameLayers& layers() const;

 private:
  ModeRunner();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace vlight::modes
