// The synthetic capture (Embree 3): renders a scene lit by one point light per planned position
// into a dataset package, and renders ground truth for any virtual light (position, direction,
// cone; no cone = omnidirectional point light) for accuracy measurements.
//
// Light transport: direct light only, inverse-square falloff, hard shadows (one occlusion
// ray), Lambert + normalised Blinn-Phong lobe. Primary hits are cached in a G-buffer since the
// camera never moves; each light then costs one shadow ray per camera sample.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>

#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/types.h"

namespace vlight::capture {

class SynthRenderer {
 public:
  // Builds the Embree scene and the G-buffer. Fails on a mesh that does not load.
  static Expected<SynthRenderer> create(const Scene& scene);
  SynthRenderer(SynthRenderer&&) noexcept;
  SynthRenderer& operator=(SynthRenderer&&) noexcept;
  ~SynthRenderer();

  const lightfield::Camera& camera() const;
  // Scene-linear RGB of the scene lit by `light` alone (its cone through lightfield's
  // spot_factor, so ground truth and relighting share one spot model). Parallel (oneTBB).
  lightfield::Image render(const lightfield::VirtualLight& light) const;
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

// Renders one image per planned light into a package at `destination` (atomic write; planar
// domain Z = 0, the scene's camera, ambient.exr = mean of the captured images).
Status synth_package(const Scene& scene, const CapturePlan& plan,
                     const std::filesystem::path& destination, const SynthOptions& options = {});

}  // namespace vlight::capture
