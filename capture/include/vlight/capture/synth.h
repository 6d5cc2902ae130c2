// The synthetic capture (Embree 3): renders a scene lit by one point light per planned position
// (or one distant light per planned direction) into a dataset package, and renders ground truth
// for any virtual light (position, direction, cone; no cone = omnidirectional point light) or
// distant light for accuracy measurements.
//
// Light transport: direct light only, inverse-square falloff (none for distant lights), hard
// shadows (one occlusion ray), Lambert + normalised Blinn-Phong lobe. Primary hits are cached in a
// G-buffer since the camera never moves; each light then costs one shadow ray per camera sample.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>

#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/shadow.h"
#include "vlight/lightfield/types.h"

namespace vlight::capture {

// How a renderer finds surfaces: Embree always, or, for a scene made only of planes, the planes'
// equations (each view-to-plane and plane-to-light mapping a homography): no ray tracer, and no
// shadows between the planes.
enum class Geometry { kRayTraced, kPlanesOnly };

class SynthRenderer {
 public:
  // Builds the Embree scene and the G-buffer. Fails on a mesh that does not load.
  static Expected<SynthRenderer> create(const Scene& scene);
  // kPlanesOnly fails unless every shape is a plane.
  static Expected<SynthRenderer> create(const Scene& scene, Geometry geometry);
  static bool planes_only(const Scene& scene);
  SynthRenderer(SynthRenderer&&) noexcept;
  SynthRenderer& operator=(SynthRenderer&&) noexcept;
  ~SynthRenderer();

  const lightfield::Camera& camera() const;
  // Scene-linear RGB of the scene lit by `light` alone (its cone through lightfield's
  // spot_factor, so ground truth and relighting share one spot model). Parallel (oneTBB).
  lightfield::Image render(const lightfield::VirtualLight& light) const;
  // `shadows` false: unshadowed (the geometry-based modes bring every shadow through M).
  lightfield::Image render(const lightfield::VirtualLight& light, bool shadows) const;
  // The same into `out`, reusing its buffer (the per-frame path of the modes).
  void render(const lightfield::VirtualLight& light, bool shadows, lightfield::Image* out) const;
  // Scene-linear RGB of the scene lit by a distant light from the unit `direction_rig` (rig
  // frame, object -> light; normalised here) whose irradiance at normal incidence is what the
  // scene's light_intensity x `intensity_rgb` gives at 1 m: no falloff across the object, shadow
  // rays unbounded. A directional package's image i is this for its light i's direction and
  // intensity 1, up to half-float rounding. A zero or non-finite direction gives black.
  lightfield::Image render_distant(const glm::dvec3& direction_rig,
                                   const glm::dvec3& intensity_rgb) const;
  // Rows [y0, y1) of the same into `image` (the whole image's base pointer, interleaved RGB of
  // the camera's size): serial, thread-safe, allocates nothing (a producer's rows).
  void render_rows(const lightfield::VirtualLight& light, bool shadows, int y0, int y1,
                   float* image) const;
  Geometry geometry() const;
  // Each pixel's first sample's surface point (the shadow projection's G-buffer).
  lightfield::WorldPoints world_points() const;
  // From any camera (a light's), each pixel's distance to the first surface along its centre
  // ray, metres (+inf: none). `rig_to_scene` places the scene (a posed real object: the inverse
  // of its pose; rigid). `depth` gets width * height floats.
  void trace_depth(const lightfield::Camera& camera, std::vector<float>* depth,
                   const glm::dmat4& rig_to_scene = glm::dmat4(1.0)) const;
  // The scene under uniform ambient light of radiance `level` (no shadows): albedo * level.
  lightfield::Image render_ambient(double level) const;
  // Each pixel's distance along its camera ray to the surface (the mean of its samples' hits),
  // metres, one channel; 0 where every sample missed.
  lightfield::Image depth() const;
  // Rays traced so far (primary + shadow), for the rays-per-second benchmark.
  uint64_t rays_traced() const;

 private:
  struct Impl;
  explicit SynthRenderer(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

struct SynthOptions {
  bool progress = true;  // progress on stderr
  // Called after each image is added (index, count); tests use it to stop a write midway.
  std::function<void(int, int)> on_image;
};

// Renders one image per planned light into a package at `destination` (atomic write; the
// scene's camera, ambient.exr = mean of the captured images). A plan of positions gives a planar
// package (the light plane Z = the lights' mean Z), a plan of directions a directional one
// (object_center = the scene's, each image SynthRenderer::render_distant of its direction).
Status synth_package(const Scene& scene, const CapturePlan& plan,
                     const std::filesystem::path& destination, const SynthOptions& options = {});

}  // namespace vlight::capture
