// The viewer's frame logic, window-free (the window in window.h only shows what this makes):
// where each frame's pose comes from (mouse and keys through the controller, a recorded path,
// a tracker over OSC), which relighter renders it (the same compositor as `vlight render`),
// images loading in the background with stand-ins, and the recording of the poses shown.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/relighter.h"
#include "vlight/viewer/controller.h"

namespace vlight::viewer {

struct ViewerOptions {
  // "vv": a package, relit (the image-based mode). "rv" / "vr": the geometry-based modes on a
  // virtual world (DESIGN.md; modes/): RV rigid with `model`, RV non-rigid with `camera`, VR with
  // `model` and `projector`.
  std::string mode = "vv";
  std::filesystem::path package;
  std::filesystem::path world;  // rv / vr (the room): a vlight.scene; empty = the sample
  double ambient_level = -1.0;  // < 0: the world's ambient_level
  std::filesystem::path model;  // the real (rv) or virtual (vr) object's mesh
  double model_scale = 1.0;
  std::filesystem::path model_pose;  // object poses CSV, looping; OSC /vlight/object overrides
  std::optional<glm::dvec3> model_position, model_rotation_deg;  // a fixed object pose
  std::string camera;                     // rv non-rigid: frames (folder, video, device)
  std::filesystem::path intrinsics;       // rv non-rigid: the light camera's intrinsics JSON
  float t1 = 0.2f, t2 = 0.4f, m0 = 0.0f;  // Eq. 2
  int shadow_size = 512;
  std::filesystem::path
      projector;  // vr: the projector's intrinsics and cone (its pose is the light's)
  double soft_edge_px = 0.0;
  // The methods the method keys cycle through; the first is shown first. Empty = the
  // registry's default set for the package's domain (methods.h), starting at the default
  // method, as `vlight render` does.
  std::vector<std::string> methods;
  // Start-up cone (none = omnidirectional, as `vlight render` without --cone; the cone key
  // turns on FlashlightController::kDefaultConeDeg).
  std::optional<double> cone_deg;
  double ambient_t = lightfield::kDefaultAmbientT;  // Eq. 1's t at start-up
  double falloff = 0.2;
  // A start-up pose (as `vlight render --pos/--dir`; no direction = aimed at the object).
  std::optional<glm::dvec3> position, direction;
  int osc_port = -1;  // -1 = no tracker; 0 = any free port
  std::string osc_bind = "127.0.0.1";
  std::filesystem::path path;  // pose path to play (loops)
  // Path rows without a cone get this one (none = omnidirectional), as `vlight render --path`.
  std::optional<double> path_cone_deg;
  std::filesystem::path record;    // CSV of the poses shown, written at the end
  bool background_loading = true;  // false: every image is read before the first frame
  // Bytes of the package's images kept in memory (Package::set_cache_budget; 0: all). Within a
  // budget the package does not fit in, the images nearest the light are kept, loaded in the
  // background as it moves (the others stand in meanwhile).
  uint64_t cache_budget = 0;
  bool layers = false;  // start in the layers view
  // neural (issue 18): while the light moves, frames come from the model's student when the
  // teacher's last frame took longer than this many ms; once the light has been still for
  // kStillMs, the teacher renders it again. < 0: never the student.
  double student_above_ms = 33.0;
  static constexpr double kStillMs = 100.0;
  // Window-only settings (window.h): the frame count and screenshot of a scripted run.
  int frames = 0;                    // 0 = interactive until the window closes
  std::filesystem::path screenshot;  // PNG of the last frame (with frames > 0)
  bool screenshot_overlay = false;   // the screenshot includes the overlay
  bool overlay = true;
  bool vsync = false;
  Status check() const;  // first invalid field, named as the CLI option
};

// The default method list for a package: the registry's default set for its domain.
std::vector<std::string> default_methods(const lightfield::Manifest& manifest);

struct FrameReport {
  uint64_t frame = 0;     // frames stepped
  uint64_t rendered = 0;  // frames whose image was recomputed
  lightfield::VirtualLight light;
  std::string pose_source;        // "mouse", "path", "osc", "start"
  std::string method;             // the method that rendered the frame
  bool stand_in_student = false;  // neural's student rendered it while the light moved
  std::string preparing;          // a method being built (a fit), not shown yet
  std::string method_error;       // why the last method asked for could not be built
  lightfield::FrameInfo info;     // query, weights (grid indices), stand-ins
  std::vector<int> light_ids;     // the weighted lights' ids, as info.weights
  double ambient_t = 0.0;
  bool layers = false;
  int loaded = 0, total = 0;  // images in memory / in the package
  std::string load_error;     // the first image the loader could not read
  uint64_t osc_good = 0, osc_malformed = 0;
  int osc_port = -1;
  double render_ms = 0.0;  // the last recomputed frame
  // rv / vr: the object's pose, the share in shadow and for filmed frames the share darker than
  // t1 (the bright-screen check), as modes::ModeFrame defines them for `vlight rv` / `vr` too.
  glm::dvec3 object_position{0.0}, object_rotation_deg{0.0};
  double shadow_fraction = 0.0, dark_fraction = 0.0;
  uint64_t frames_with_stand_ins = 0;
};

class ViewerSession {
 public:
  // Opens the package, starts the background loader and the OSC receiver, reads the path.
  static Expected<std::unique_ptr<ViewerSession>> open(const ViewerOptions& options);
  ~ViewerSession();

  FlashlightController& controller();
  const lightfield::LightGrid* grid() const;  // the package's lights (the map); null in rv / vr
  const lightfield::Camera& view_camera()
      const;                        // the frame's camera (package, world or projector)
  bool is_loaded(int light) const;  // light `light`'s image is in memory (the map)

  // One frame: the path's next pose, or the latest tracker pose when a new one arrived, or the
  // controller's; re-renders when the pose, the settings or the loaded images changed.
  // Returns whether frame() changed. Fails only when an image cannot be read at all.
  Expected<bool> step();
  // Scene-linear RGB of the last frame: the camera's size, or the layers view (S, M, K, A, I
  // side by side, five times as wide).
  const lightfield::Image& frame() const;
  const FrameReport& report() const;
  // Blocks until every image is loaded and a method being fitted is ready: a scripted run's
  // last frame (the screenshot) is the complete frame, not one with stand-ins.
  void wait_ready();
  // Called from the tracker's and the loader's threads when a new pose or image arrives (the
  // window posts an empty event to wake its wait). Set before the first step.
  void set_wake(std::function<void()> wake);
  // The user took the light (mouse, scroll, drag): a playing path stops.
  void stop_path();
  // Writes the recording (--record), if any. Called by the window at the end.
  Status finish();

 private:
  ViewerSession();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The layers view: S, M, K, A, I side by side (M and K grey), one image.
lightfield::Image layers_mosaic(const lightfield::FrameLayers& layers);

}  // namespace vlight::viewer
