// Ingest of real photographs into a package: a folder of images in any format OpenImageIO reads,
// plus where each light stood (a capture plan, an RTI .lp file, or a CSV of file,x,y,z).
// Every photograph is checked (readable, same size and channel count as the first, declared
// size under a limit) before it is decoded; a bad one stops the ingest or, with skip_bad, is
// left out, and is always reported by name. Converted images are kept in a work directory beside
// the destination until the package is committed, so an interrupted ingest run again reuses
// them and produces the same package.
#pragma once

#include <array>
#include <filesystem>
#include <functional>
#include <glm/glm.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/limits.h"
#include "vlight/lightfield/types.h"

namespace vlight::capture {

struct IngestOptions {
  std::filesystem::path folder;  // the photographs
  // Exactly one of: a vlight plan (photographs in file-name order; a plan of directions makes a
  // directional package), an RTI .lp (directional), a CSV of `file,x,y,z` rows (planar, metres,
  // rig frame).
  std::filesystem::path plan, lp, csv;
  // ... or the lights given here (`capture ingest --calibrate`: capture calibrate's): each
  // photograph's file name in `folder` and its light, a position (rig frame, metres) or, with
  // `lights_directional`, a unit direction towards the light.
  struct Light {
    std::string file;
    glm::dvec3 coord{0.0};
  };
  std::vector<Light> lights;
  bool lights_directional = false;
  std::string lights_source = "calibrated";  // what the manifest names as the capture plan
  // The camera (intrinsics, rig_to_camera) the lights were found with, for the manifest (and the
  // photographs' size after cropping and resizing must be its); none = a 30-degree default.
  std::optional<lightfield::Camera> camera;
  std::string colorspace = "srgb";         // of the photographs: srgb, linear, or an OCIO space
  std::filesystem::path ocio_config;       // for other spaces; empty = $OCIO
  std::filesystem::path ambient;           // dark frame / ambient photograph: subtracted and kept
  bool normalize_exposure = false;         // scale by EXIF exposure time x ISO / f-number^2
  std::optional<std::array<int, 4>> crop;  // x, y, width, height in photograph pixels
  int max_size = 0;                        // longest side after cropping; 0 = keep
  bool skip_bad = false;
  int64_t max_pixels = kMaxImagePixels;  // declared size limit, checked before decoding
  bool progress = true;
  // Called after each photograph is converted (index, count); returning false interrupts the
  // ingest (tests use it to simulate a crash).
  std::function<bool(int, int)> on_image;

  Status check() const;  // the first invalid field
};

struct IngestReport {
  int images = 0;                     // in the package
  int reused = 0;                     // taken from an interrupted earlier run
  std::vector<std::string> skipped;   // "name: why", with skip_bad
  std::vector<std::string> warnings;  // from the light file, EXIF, ...
};

// Whether a file is a photograph ingest and calibrate read, by its extension (the formats
// OpenImageIO reads: JPEG, PNG, TIFF, EXR, camera raw, ...).
bool is_image_file(const std::filesystem::path& file);

Expected<IngestReport> ingest(const IngestOptions& options,
                              const std::filesystem::path& destination);

}  // namespace vlight::capture
