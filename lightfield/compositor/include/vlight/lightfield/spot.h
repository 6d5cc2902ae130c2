// Spot model (paper Sect. 5.3): a cone from the flashlight's position along its direction.
// Cut by the proxy plane at the object's distance, its footprint shrinks as the light
// approaches the object and grows as it moves away; mapped into the image through the camera.
#pragma once

#include <glm/glm.hpp>

#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

// Angular profile of the cone, in [0, 1]: 1 inside the inner cone, 0 outside the cone's
// half-angle, a smoothstep in cos(angle) across the edge band (`falloff` of the half-angle).
// 1 everywhere for an omnidirectional light.
double spot_factor(const VirtualLight& light, const glm::dvec3& point_rig);

// Precomputed constants for evaluating spot_factor quickly over many points.
struct SpotProfile {
  bool omni = true;
  glm::dvec3 position{0.0};
  glm::dvec3 axis{0.0, 0.0, 1.0};  // unit
  double cos_outer = -1.0;         // cos(half-angle)
  double cos_inner = -1.0;         // cos(half-angle * (1 - falloff))

  static SpotProfile from(const VirtualLight& light);
  // Profile value for the cosine of the angle between the axis and the direction to a point.
  double value_from_cos(double cos_angle) const;
};

// Spot mask K over the image: each pixel's ray meets the proxy plane (parallel to the light
// plane, through the object centre) at X; K = spot profile at X. `mask` has width * height
// floats. Omnidirectional lights give K = 1. Rays that miss the proxy plane give K = 0.
void spot_mask(const Camera& camera, const LightDomain& domain, const VirtualLight& light,
               float* mask);

// Rows [y_begin, y_end) of the spot mask into `mask_rows` ((y_end - y_begin) * width floats).
void spot_mask_rows(const Camera& camera, const LightDomain& domain, const VirtualLight& light,
                    int y_begin, int y_end, float* mask_rows);

// Radius (metres) of the cone's footprint on the proxy plane when the light points straight
// at it: distance * tan(half-angle). For tests and the overlay.
double footprint_radius_m(const LightDomain& domain, const VirtualLight& light);

}  // namespace vlight::lightfield
