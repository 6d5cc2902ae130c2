// Light-space flow (issue 13, the method flow): how image content — a cast shadow's edge, a
// highlight — moves between the photographs of two neighbouring lights, so that a query
// between them can move it there instead of cross-fading two copies. A field is estimated once
// per pair of neighbouring lights (DIS optical flow, OpenCV's video module) and kept in the
// package (`vlight prepare PKG --flow`, Manifest::flow) or, without one, at the method's
// start-up.
#pragma once

#include <filesystem>
#include <functional>
#include <utility>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

// Fields are estimated and kept at 1/scale of the image size, at most this many pixels a side.
inline constexpr int kFlowFieldMaxSide = 480;
inline constexpr int kMinFlowSide = 16;  // smaller fields move nothing (light_flow_field)
int flow_scale_for(const Camera& camera);

// The field of Manifest::flow's layout (FlowFields): at each of its pixels, the motion from
// image a's content to image b's in full-resolution pixels (channels 0 and 1; 0 where the
// reliability is) and its reliability in [0, 1] (channel 2). Fields under kMinFlowSide pixels
// a side are all zero. The motion is estimated on each image's luminance
// over the brighter of the two at that pixel (1 where a pixel is lit in both, low where only
// the other lights it), so that shadows and highlights, not texture, are what moves. The
// reliability is 0 where the two are alike (the darker over half the brighter) or both dark,
// and falls with the forward-backward inconsistency (from 1 within 5 pixels and half the motion).
// With `typical` (typical_luminance, the field's size; empty: none), it is also 0 near a
// pixel where either image is a highlight (above 2.25 x typical; full below 1.5 x): a glossy
// highlight changes shape between lights rather than moving, and is left to the blend.
Expected<Image> light_flow_field(const HalfImage& a, const HalfImage& b, int width, int height,
                                 int scale, const std::vector<float>& typical = {});

// Each field pixel's typical luminance over the package's images (at most 64 of them, evenly
// spread): the value three quarters of them are under, the level a cast shadow darkens and a
// highlight lifts (light_flow_field's `typical`).
Expected<std::vector<float>> typical_luminance(
    int images, const std::function<Expected<const HalfImage*>(int)>& image, int width, int height);

// The pairs of grid samples (i < j) whose fields a layout needs: its Delaunay triangulation's
// edges, and with `neighbours` > 0 each sample's that many nearest neighbours too (so that the
// layouts with one light left out, leave-one-out's, find theirs stored).
std::vector<std::pair<int, int>> flow_edges(const LightGrid& grid, int neighbours = 0);

// vlight prepare PKG --flow: the fields of flow_edges(whole layout, neighbours), estimated in
// parallel and written into the package (save_flow_fields: the package is unchanged until all
// are written). `progress(done, total)` is called from any thread.
struct FlowPreparation {
  size_t fields = 0;
  int scale = 1, width = 0, height = 0;
  double reliable = 0;  // the mean reliability over every field's pixels
  double seconds = 0;
};
Expected<FlowPreparation> prepare_package_flow(
    const std::filesystem::path& package, int neighbours,
    const std::function<void(size_t done, size_t total)>& progress = {});

}  // namespace vlight::lightfield
