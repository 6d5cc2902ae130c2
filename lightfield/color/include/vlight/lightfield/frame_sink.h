// Where a run's frames go (render --path, rv, vr): one image file, or a directory of
// frame_NNNN.EXT written into a staging directory beside it and moved in only when every frame
// is written, so that a failure leaves the output as it was. PNG is display-referred through
// the display transform (created on first use, so that EXR output never depends on $OCIO),
// EXR scene-linear.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "vlight/lightfield/display.h"
#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/image.h"

namespace vlight::lightfield {

// True when `file` ends in `lower` ignoring case (".png").
bool has_extension(const std::filesystem::path& file, const char* lower);

class FrameSink {
 public:
  // `option` names the output in messages ("-o", "--simulate"); `format` is the frames'
  // extension in a directory ("png" or "exr").
  FrameSink(std::string option, std::filesystem::path output, std::string format = "png");
  FrameSink(const FrameSink&) = delete;
  FrameSink& operator=(const FrameSink&) = delete;
  ~FrameSink();  // removes the staging directory if commit() was not reached

  // The output against the frame count (-1: not known, several): one frame -> a .png / .exr
  // file (.exr only with `layers`); several -> a directory. Returns the usage error, if any.
  Status check(int frames, bool layers);
  bool several() const { return several_; }
  std::filesystem::path dir() const;  // the output directory (several frames)

  Status open();  // creates the staging directory (several frames)
  // Where frame `i` is written now, and where it will be after commit().
  std::filesystem::path write_path(int i) const;
  std::filesystem::path final_path(int i) const;
  // Any other file of the run (a contact sheet): in the staging directory, moved in at commit.
  std::filesystem::path staged(const std::string& name) const { return staging_ / name; }
  std::filesystem::path final_named(const std::string& name) const { return dir() / name; }

  // Frame `i`, scene-linear RGB, as its file's extension says.
  Status write(int i, const Image& frame);
  Status commit();  // moves the staged files into the output directory
  // The display transform of PNG frames (created on first use).
  Expected<const DisplayTransform*> display();

 private:
  std::string option_;
  std::filesystem::path output_;
  std::string format_;
  bool several_ = false;
  std::filesystem::path staging_;
  TemporaryHold staging_hold_;  // marks the staging directory a live run's
  std::optional<DisplayTransform> display_;
};

// A run of `frames` frames into an opened `sink` of several frames, with a contact sheet
// (contact_sheet.png, at most kMaxContactSheetFrames thumbnails of `sheet_width` pixels, evenly
// spaced; 0 = automatic): `render(i, &frame)` makes frame i (scene-linear RGB of width x
// height); each is written as it comes, the sheet beside them, then the sink commits. A
// failure leaves the output as it was. Returns the median time of `render`, ms.
Expected<double> write_frame_sequence(FrameSink& sink, int frames, int width, int height,
                                      int sheet_width,
                                      const std::function<Status(int, Image*)>& render,
                                      bool progress);

}  // namespace vlight::lightfield
