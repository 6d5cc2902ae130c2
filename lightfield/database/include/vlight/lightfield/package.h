// The dataset package (DESIGN.md "Dataset package"): NAME.vlight/ with manifest.json,
// images/NNNN.exr (half-float RGB, lossless) and an optional ambient.exr. Written into a
// temporary sibling directory, fsync'd, then renamed into place.
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

inline constexpr const char* kDatasetFormat = "vlight.dataset";
inline constexpr int kDatasetVersion = 1;  // newest manifest version this build reads

struct FileEntry {
  std::string file;
  uint64_t bytes = 0;
  std::string sha256;
};

// What `vlight eval PKG --auto --save` measured best for the package (README "A package
// remembers its best method"): render and view use it when no --method is given.
// The method name is checked by whoever uses it (the registry is not this layer's).
struct Recommendation {
  std::string method;  // a stable method name, e.g. "kernel:24@display"
  // kernel's width and lambda as leave-one-out chose them (0 = not a kernel method).
  double kernel_width = 0, kernel_lambda = 0;
  // The trained model file the method renders (neural, neural-student), an absolute path: a
  // model is written outside the package. Empty = none.
  std::string model;
  double psnr_srgb8_db = 0, psnr_linear_db = 0, ms_per_frame = 0;  // as measured
  std::string protocol;  // "leave_one_out", "truth_scene", "truth_package"
  int queries = 0;
  double budget_ms = 0;  // the time budget it was chosen within, 0 = none
  std::string reason;    // eval's one-line explanation
  std::string created;   // ISO 8601 UTC
};

// Light-space flow fields (the method flow, `vlight prepare PKG --flow`): for a pair of
// neighbouring lights (a, b: indices into Manifest::lights), a half-float RGB EXR of
// width x height (the camera's size divided by `scale`, rounded up) holding at each of its pixels
// the motion of image a's content towards image b, in full-resolution pixels (R: x, G: y), and
// its reliability in [0, 1] (B; the method moves content by motion x reliability).
struct FlowEdge {
  int a = 0, b = 0;
  FileEntry entry;
};
struct FlowFields {
  int scale = 1;
  int width = 0, height = 0;
  std::string created;  // ISO 8601 UTC
  std::vector<FlowEdge> edges;
};
inline constexpr int kMaxFlowScale = 256;  // a 65,536-pixel side at 480 needs 137
inline constexpr int kMaxFlowEdgesPerLight = 64;

struct Manifest {
  int version = kDatasetVersion;
  std::string units = "m";
  std::string frame =
      "rig";  // x right, y down, z forward (camera optical frame at the grid centre)
  LightDomain domain;
  Camera camera;
  std::string color_space = "lin_rec709";  // scene-linear, Rec.709 primaries
  std::string color_encoding = "half";     // OpenEXR half float
  std::optional<FileEntry> ambient;
  // depth.exr: each pixel's distance along its camera ray to the surface, metres, in all three
  // channels (half float, so the package's image checks apply); 0 where the ray meets nothing.
  // Written by the synthetic capture; used by nearfield instead of the proxy plane.
  std::optional<FileEntry> depth;
  std::optional<FlowFields> flow;
  std::vector<LightSample> lights;
  std::string capture_plan;     // the plan it was captured from (file name or preset)
  std::string capture_device;   // e.g. "vlight capture synth"
  std::string capture_created;  // ISO 8601 UTC
  std::map<std::string, std::string> provenance;
  std::optional<Recommendation> recommendation;
};

// One problem found by check_package: the file it concerns (relative to the package, or the
// package itself), the manifest field (may be empty) and what is wrong.
struct Problem {
  std::string file;
  std::string field;
  std::string what;
  std::string to_string() const;  // "FILE: FIELD: WHAT"
};

// Parses and validates a manifest's JSON text (schema, version, finite numbers, duplicate
// lights). `file` names it in messages. Returns all problems found; `manifest` is filled
// when there are none.
std::vector<Problem> parse_manifest(const std::string& json_text, const std::string& file,
                                    Manifest* manifest);
std::string manifest_to_json(const Manifest& manifest);

// Rewrites `package`'s manifest.json (atomically) with `recommendation` in it, everything
// else unchanged; the package's files are not touched.
Status save_recommendation(const std::filesystem::path& package,
                           const Recommendation& recommendation);

// Adds flow fields to `package` (replacing any it has): edge e's field is `field(e)` (3 channels,
// the FlowFields size for `scale`; called in parallel, once per edge), written into a new folder
// of the package, then the manifest rewritten (atomically) to name them, then the old fields
// removed. Until the manifest is rewritten the package is as it was; nothing else is touched.
Status save_flow_fields(const std::filesystem::path& package, int scale,
                        const std::vector<std::pair<int, int>>& edges,
                        const std::function<Expected<Image>(size_t edge)>& field);
// The flow field size for an image of width x height at `scale`.
inline int flow_field_size(int pixels, int scale) { return (pixels + scale - 1) / scale; }

// Refuses an output path inside an existing package (its resolved path, symlinks followed): a
// package's files are written by its writers only (ingest, synth, import). The package
// directory itself as the path is not refused (its writer replaces it whole) unless
// `refuse_package_itself` (outputs that are not packages: frames, a frame directory).
Status check_outside_packages(const std::filesystem::path& output,
                              bool refuse_package_itself = false);

// A package writer's destination: absent, or a vlight package (which it replaces); anything
// else there is refused, "exists and is not a vlight package". Writers check it before work
// that a refusal would waste (ingest, before converting photographs).
Status check_package_destination(const std::filesystem::path& destination);

// Full verification: the manifest, every file's presence, byte size, SHA-256, readability,
// dimensions and channel counts. Empty result = the package is good.
std::vector<Problem> check_package(const std::filesystem::path& package);

// Hex SHA-256 of a file's bytes.
Expected<std::string> sha256_file(const std::filesystem::path& file);

// Writes a package atomically. Images go into a temporary sibling directory as they are added
// (so a large capture never sits in memory); commit() writes the manifest with sizes and
// checksums, fsyncs everything and renames the directory into place (replacing an existing
// package with renameat2(RENAME_EXCHANGE)). Destroying an uncommitted writer removes the
// temporary directory; a killed process leaves at most that temporary directory, never a
// half package at the destination.
class PackageWriter {
 public:
  // `manifest` gives everything but the lights' files, sizes and checksums.
  static Expected<PackageWriter> begin(const std::filesystem::path& destination, Manifest manifest);
  PackageWriter(PackageWriter&&) noexcept;
  PackageWriter& operator=(PackageWriter&&) noexcept;
  ~PackageWriter();

  // Writes light `index`'s image (scene-linear RGB) as images/NNNN.exr. Thread-safe for
  // distinct indices.
  Status add_image(int index, const Image& image);
  // Takes an already written half-float RGB EXR of the camera's size as light `index`'s image
  // (hard-linked when possible, else copied): how a resumed ingest reuses finished work.
  Status add_image_file(int index, const std::filesystem::path& exr);
  Status set_ambient(const Image& image);
  // `depth`: one channel (or three equal ones), metres along each pixel's ray; 0 = no surface.
  Status set_depth(const Image& depth);
  Status commit();
  const std::filesystem::path& temporary_directory() const;

 private:
  struct Impl;
  explicit PackageWriter(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

// The cache budget `--cache-mb` defaults to: a quarter of the machine's memory, at least
// 256 MiB (`vlight info` states it).
uint64_t default_cache_budget();

// An opened package: the validated manifest and its images, loaded lazily (thread-safe) and
// kept (within a budget: set_cache_budget). Opening checks the manifest and every image's byte
// size; loading an image checks its SHA-256 and header before decoding it; check_package verifies
// everything up front.
class Package {
 public:
  static Expected<Package> open(const std::filesystem::path& package);
  Package(Package&&) noexcept;
  Package& operator=(Package&&) noexcept;
  ~Package();

  const Manifest& manifest() const;
  const std::filesystem::path& path() const;
  int size() const;  // number of lights
  // Light `index`'s image; loads it on first use. Fails on an unreadable or mis-sized file.
  Expected<const HalfImage*> image(int index) const;
  // The ambient view: ambient.exr when the package has one, else the mean of all images
  // (a "dim average", computed once on first use).
  Expected<const HalfImage*> ambient() const;
  // The depth map (see Manifest::depth), or null when the package has none.
  Expected<const HalfImage*> depth() const;
  // Flow edge `edge`'s field (Manifest::flow->edges[edge]); loads it on first use.
  Expected<const HalfImage*> flow_field(int edge) const;
  bool is_loaded(int index) const;
  bool ambient_loaded() const;  // ambient() would return at once

  // The image cache (issue 14). Light images are kept once loaded until the cache holds more
  // than its budget (0, the default: no budget, everything kept); then the least recently used
  // are evicted, but only when no FrameScope is alive. A pointer from image() is valid while a
  // FrameScope on this package is alive, or, without a budget, for the package's life; the
  // ambient view, depth map and flow fields are never evicted (nor counted).
  class FrameScope {
   public:
    explicit FrameScope(const Package& package);
    ~FrameScope();  // the last one out trims the cache to its budget
    FrameScope(const FrameScope&) = delete;
    FrameScope& operator=(const FrameScope&) = delete;

   private:
    const Package* package_;
  };
  void set_cache_budget(uint64_t bytes);  // trims at once (when no frame is in flight)
  uint64_t cache_budget() const;
  uint64_t cache_bytes() const;       // light images held
  uint64_t evictions() const;         // light images evicted so far
  uint64_t cache_peak_bytes() const;  // the most light-image bytes held at once so far
  uint64_t image_bytes() const;       // one light image's pixels (width x height x 3 halves)
  // Evicts lowest `score(light)` first (e.g. the farthest from where the light is going) until
  // within the budget; nothing when a frame is in flight. Safe from any thread holding no
  // pointer from image() outside a FrameScope.
  void trim(const std::function<double(int)>& score) const;

 private:
  struct Impl;
  explicit Package(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vlight::lightfield
