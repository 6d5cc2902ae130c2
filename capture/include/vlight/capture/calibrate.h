// Light calibration from reflective spheres (issue 16): each photograph's light from the specular
// highlight on one or more glossy spheres photographed beside the object, as RTI tools do
// (RTIBuilder's highlight detection), and, for near lights such as the paper's planar rig, the
// light's position from two or more spheres.
//
// Per sphere, once: its outline (automatic: a Hough circle in the photographs' mean image,
// refined from sub-pixel edges on radial profiles; or given). With the camera known, the outline
// is fitted as the cone of rays tangent to the sphere (exact under perspective: the outline is
// an ellipse in the image), which gives the direction to the sphere's centre and its angular
// radius; without it, a circle, and an orthographic model.
// Per photograph and sphere: the highlight's centroid (the pixels above half the way from the
// disc's median to its maximum, weighted by their excess); its camera ray meets the sphere at
// P with normal n, and the light is along the mirror direction L = 2 (n.v) n - v (v towards the
// camera). Directions from several spheres are averaged; with the sphere's radius in metres
// the spheres' centres, hence P, are metric, and the light's position is the least-squares
// intersection of the rays P + s L.
#pragma once

#include <filesystem>
#include <glm/glm.hpp>
#include <optional>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/types.h"

namespace vlight::capture {

// A sphere's outline in the image: centre and radius in pixels (pixel (i, j) covers [i, i+1)).
struct SphereOutline {
  glm::dvec2 center{0.0};
  double radius = 0;
};

struct CalibrateOptions {
  // The spheres' outlines; empty = found automatically (`max_spheres` at most).
  std::vector<SphereOutline> spheres;
  int max_spheres = 4;
  // The spheres' radius in metres (all the same): needed for positions; 0 = directions only.
  double sphere_radius_m = 0;
  // The camera (intrinsics; rig_to_camera places the rig frame): perspective rays. None: an
  // orthographic model (directions only, good for a long lens).
  std::optional<lightfield::Camera> camera;
  bool skip_bad = false;  // leave out (and report) a photograph that fails, instead of failing
  bool progress = true;
  int64_t max_pixels = kMaxImagePixels;
};

// One sphere as fitted: its outline, and with a camera, the unit direction to its centre
// (camera frame), its angular radius and, with sphere_radius_m, its centre (rig frame, metres).
struct SphereFit {
  SphereOutline outline;
  double edge_rms_px = 0;  // the outline's edge points from the fit, RMS
  int edge_points = 0;
  std::optional<glm::dvec3> center_rig;  // metric, with a camera and sphere_radius_m
};

struct CalibratedLight {
  std::string file;  // the photograph's file name
  // Unit direction towards the light, rig frame: the mean over the spheres (a distant light's).
  glm::dvec3 direction{0.0};
  double direction_spread_deg = 0;  // the largest angle between two spheres' directions
  // With two or more spheres and a metric radius: the rays' least-squares intersection (rig
  // frame, metres) and its RMS distance from the rays.
  std::optional<glm::dvec3> position;
  double residual_m = 0;
  std::vector<std::optional<glm::dvec2>> highlights;  // per sphere (pixels); none = not seen
  std::vector<int> highlight_pixels;  // per sphere: the highlight's pixels above half its peak
};

struct RejectedPhoto {
  std::string file;
  std::string reason;
};

// Whether the positions lie on a plane (the paper's grid): its unit normal, signed distance
// from the rig origin (n . x = distance), and the positions' RMS and largest distance from it.
struct PlaneFit {
  glm::dvec3 normal{0.0, 0.0, 1.0};
  double distance_m = 0;
  double rms_m = 0, max_m = 0;
};

struct Calibration {
  int width = 0, height = 0;
  lightfield::Image mean;  // the photographs' mean (RGB, as read): the check drawing's backdrop
  std::vector<SphereFit> spheres;
  std::vector<CalibratedLight> lights;  // photographs in name order, rejected ones left out
  std::vector<RejectedPhoto> rejected;
  std::optional<PlaneFit> plane;  // with positions of 3 lights or more
  bool positions() const { return !lights.empty() && lights.front().position.has_value(); }
};

// The photographs (in this order): every image file in a folder, by name.
Expected<std::vector<std::filesystem::path>> list_photographs(const std::filesystem::path& folder);

// Calibrates from the photographs (files; errors and rejections name them).
Expected<Calibration> calibrate(const std::vector<std::filesystem::path>& photos,
                                const CalibrateOptions& options);
// The same on images in memory (`names` name them), for tests and benchmarks.
Expected<Calibration> calibrate_images(const std::vector<lightfield::Image>& images,
                                       const std::vector<std::string>& names,
                                       const CalibrateOptions& options);

// Writes the lights as an RTI .lp (directions) or vlight's file,x,y,z CSV (positions: fails
// without them), by the file's extension; `capture ingest --lp / --csv` reads either.
Status write_calibration(const std::filesystem::path& file, const Calibration& calibration);
// The check drawing: the photographs' mean image with each sphere's outline, each highlight
// and its photograph's number (1-based, name order).
Status draw_calibration(const std::filesystem::path& png, const Calibration& calibration);
// Every figure as JSON: spheres, lights with residuals, rejected photographs, the plane.
std::string calibration_json(const Calibration& calibration);

}  // namespace vlight::capture
