// The `nearfield` method (DESIGN.md "Selection and interpolation"), beyond the paper's
// whole-image selection: each pixel's surface point X (on the proxy plane through the object
// centre, parallel to the light plane) has its own captured light, where the line from X through
// the virtual light P meets the light plane (at Q). A captured light at Q lights X from the same
// direction as P does, so the pixel blends the images around Q, scaled by the inverse-square
// ratio |Q - X|^2 / |P - X|^2. On the light plane at a captured light it reproduces the
// photograph exactly. With a depth map, X is the pixel's own surface point instead of the proxy
// plane's. Weights are evaluated on a coarse lattice of pixels and interpolated
// bilinearly, so a frame costs a few thousand queries and one blend whose inputs change per cell.
#pragma once

#include <cstdint>
#include <vector>

#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/interpolants.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/types.h"

namespace vlight::lightfield {

// Lattice spacing: about 1/30 of the image width, a multiple of 8 pixels in [16, 64] (64 at
// 1920 wide, 16 below 600), so that the weights are sampled about equally finely at every
// resolution.
int nearfield_lattice_px(int image_width);
inline constexpr int kMaxNearfieldCellInputs = 4 * 8;  // 4 corners x at most 8 lights each

class NearfieldSelector {
 public:
  // `base` gives the weights at each lattice node (delaunay, or knn:K with K <= 8). The grid,
  // interpolant and camera must outlive the selector. Planar domains only.
  NearfieldSelector(const LightGrid& grid, const Interpolant& base, const Camera& camera);

  // Computes the lattice for `light` (not thread-safe; allocates only on the first frame). Each
  // light's weight is multiplied by `sample_scale[sample][c]` (intensity, exposure and the
  // (1 - t) of Eq. 1). `global` is the light's whole-image query: its status decides whether
  // the frame is lit at all, and stands in for nodes whose pixel ray misses the proxy plane.
  void prepare(const VirtualLight& light, const LightQuery& global,
               const std::vector<glm::dvec3>& sample_scale);

  // A depth map (Manifest::depth: distance along each pixel's ray, three equal half channels, the
  // camera's size; null = none): nodes take their surface point from it where it is positive,
  // else from the proxy plane. Must outlive the selector.
  void set_depth(const HalfImage* depth) { depth_ = depth; }

  // The lights the prepared frame uses (each once): load their images before blend_rows.
  const std::vector<int>& used_samples() const { return used_; }
  int lattice_px() const { return lattice_px_; }

  // Blends rows [y_begin, y_end) into `out` (the whole image's base pointer, RGB float), with
  // `images[sample]` the interleaved RGB binary16 pixels of each used sample. Thread-safe.
  // With `eq1` (its layers at row y_begin's first pixel), each row gets the rest of Eq. 1 as
  // soon as it is blended, while it is in the first-level cache.
  void blend_rows(int y_begin, int y_end, const std::vector<const uint16_t*>& images, float* out,
                  const Eq1Layers* eq1 = nullptr) const;

  // The weights at one pixel as the lattice interpolates them (sample, weight incl. scale of
  // channel 0). For tests and the overlay.
  std::vector<std::pair<int, double>> weights_at(int x, int y) const;

 private:
  struct Cell {
    int count = 0;
    int sample[kMaxNearfieldCellInputs];
    float scale[kMaxNearfieldCellInputs][3];
    float w[kMaxNearfieldCellInputs][4];  // at corners (x0,y0), (x1,y0), (x0,y1), (x1,y1)
  };
  struct Node {
    int count = 0;
    int sample[8];
    double w[8];  // interpolant weight x inverse-square ratio
  };
  const LightGrid* grid_;
  const Interpolant* base_;
  Camera camera_;
  int lattice_px_ = 8;
  const HalfImage* depth_ = nullptr;
  int nx_ = 0, ny_ = 0;  // cells
  std::vector<Node> nodes_;
  std::vector<Cell> cells_;
  std::vector<int> used_;
  std::vector<char> seen_;
};

}  // namespace vlight::lightfield
