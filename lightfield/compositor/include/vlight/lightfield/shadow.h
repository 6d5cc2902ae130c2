// Shadow projection (paper Fig. 6, DESIGN.md "Compositor and shadow projection"): a shadow image
// Ml seen from the virtual light Pl is projected onto the world and viewed from the viewpoint Pv,
// giving the shadow factor M of Eq. 1. Shared by the geometry-based modes (RV rigid, RV
// non-rigid, VR); no ray tracing here: the world points come from the mode's renderer.
#pragma once

#include <glm/glm.hpp>
#include <vector>

#include "vlight/lightfield/image.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

// Each view pixel's world point (rig frame), from Pv's G-buffer; cached while Pv is still.
struct WorldPoints {
  int width = 0, height = 0;
  std::vector<glm::vec3> position;
  std::vector<uint8_t> valid;  // 0 where the pixel's ray meets nothing
};

// A shadow image Ml(xl, yl) in the light's own pixels: the shadow factor (M0 <= f <= 1, 1 = lit)
// and the distance from the light's centre to the occluder that casts it. A world point is
// shadowed by an occluder nearer the light than itself; depth 0 = in front of everything (a
// filmed real object, whose distance is unknown), +inf = no occluder.
struct ShadowImage {
  Camera camera;  // the light's camera: centre at Pl, looking along its direction
  std::vector<float> factor;
  std::vector<float> depth;

  // All lit: factor 1, depth +inf.
  static ShadowImage lit(const Camera& camera);
  // Occluders at the given distances (finite = an occluder) cast factor `m0`.
  static ShadowImage from_depth(const Camera& camera, const std::vector<float>& depth, float m0);
  // Joins another image of the same camera: the darker factor where its occluder is nearer.
  void join(const ShadowImage& other);
};

// The light's camera: a square pinhole of `size` pixels at the light's position looking along its
// direction, its field of view twice the cone's half-angle (120 degrees omnidirectional). Image
// x runs along the rig's x as far as the direction allows (an up vector of rig -y).
Camera light_camera(const VirtualLight& light, int size);

// Fig. 6: M at each view pixel = Ml (bilinear) at its world point's projection into the light's
// image, counting only occluders nearer the light than the point (a depth bias of 1 mm plus 0.5%);
// 1 outside the light's frustum, behind it, or where the pixel has no world point. `M` has
// width * height floats.
void project_shadow(const ShadowImage& Ml, const WorldPoints& view, float* M);
// The same for the view pixels [p0, p1) (row-major) into M[0, p1 - p0): serial, a producer's rows.
void project_shadow_span(const ShadowImage& Ml, const WorldPoints& view, size_t p0, size_t p1,
                         float* M);

// The spot mask K at each view pixel's world point (the cone's angular profile; 1 for an
// omnidirectional light, 0 where there is no world point).
void spot_mask_points(const VirtualLight& light, const WorldPoints& view, float* K);
void spot_mask_points_span(const VirtualLight& light, const WorldPoints& view, size_t p0, size_t p1,
                           float* K);  // pixels [p0, p1) into K[0, p1 - p0)

// A projector's K at the view pixels [p0, p1): 1 where the world point falls inside its image
// (its frustum), 0 elsewhere; into K[0, p1 - p0).
void frustum_mask_points_span(const Camera& camera, const WorldPoints& view, size_t p0, size_t p1,
                              float* K);

// Eq. 2 on a frame filmed from the light (RV non-rigid): brightness l = Rec.709 luma of the
// (display-encoded, 0..1) frame; Ml = shadow_factor(l, t1, t2, m0); depth 0 where Ml < 1.
ShadowImage shadow_from_frame(const Camera& light_camera, const Image& frame, float t1, float t2,
                              float m0);

// The fraction of a frame's pixels darker than t1 (luma): the paper's bright-screen assumption
// (the displayed world is bright, real objects dark) holds when only the real object is dark.
double dark_fraction(const Image& frame, float t1);

}  // namespace vlight::lightfield
