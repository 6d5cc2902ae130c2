// `vlight view`: the window (GLFW, OpenGL 3.3 core) that shows a ViewerSession's frames, with
// the Dear ImGui overlay, and the scripted runs (--frames, --screenshot) tests and benchmarks use.
// The frame is computed on the CPU by the session (the compositor of `vlight render`) and shown
// as a texture; OpenGL only displays it.
#pragma once

#include <filesystem>
#include <memory>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/viewer/session.h"

namespace vlight::viewer {

// Per drawn frame (the most recent ~100,000), milliseconds: the whole frame (events to swap), the
// session's step (selection and CPU render), the display conversion and texture upload, drawing and
// the swap.
struct FrameTimes {
  std::vector<double> total_ms, step_ms, upload_ms, draw_ms;
};

struct RunStats {
  int frames = 0;        // frames drawn
  double seconds = 0.0;  // since the window opened
  double fps = 0.0;      // 1000 / the mean drawn frame's ms (idle waits not counted)
  double median_frame_ms = 0.0;
  double median_step_ms = 0.0, median_upload_ms = 0.0, median_draw_ms = 0.0;
  int window_width = 0, window_height = 0;
  std::string gl_renderer, gl_version;
  FrameReport last;  // the session's report of the last frame
};

class Viewer {
 public:
  // Opens the session and the window. With no display: an error saying so (one line).
  static Expected<std::unique_ptr<Viewer>> open(const ViewerOptions& options);
  ~Viewer();

  // One frame: events, the session's step, upload, draw, overlay, swap. `screenshot`: also
  // writes this frame as a PNG (the frame alone, or the whole window with the overlay).
  Status frame(const std::filesystem::path& screenshot = {});
  bool should_close() const;
  ViewerSession& session();
  const FrameTimes& times() const;
  RunStats stats() const;

 private:
  Viewer();
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// The command: interactive until the window closes, or options.frames frames and the
// screenshot; then the recording. Errors are one line.
Expected<RunStats> run_viewer(const ViewerOptions& options);

}  // namespace vlight::viewer
