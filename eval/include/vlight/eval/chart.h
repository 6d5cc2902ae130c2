// The accuracy-against-speed chart of an evaluation: one labelled marker per method, accuracy
// (PSNR, linear y axis) against time per frame (log10 x axis), with the Pareto front joined by a
// line. Drawn with PLplot's pngcairo device.
#pragma once

#include <filesystem>
#include <glm/glm.hpp>
#include <string>
#include <vector>

#include "vlight/lightfield/expected.h"

namespace vlight::eval {

struct ChartPoint {
  std::string label;    // written next to the marker (UTF-8; longer than 120 bytes is cut)
  double ms_per_frame;  // finite and > 0
  double accuracy_db;   // finite
  bool pareto = false;  // on the Pareto front: joined by the front line (see pareto_front)
  // Points of one non-empty series (one method over its parameter: kernel:6 ... kernel:N)
  // are joined by a dashed line in ms order: that method's own accuracy-speed front.
  std::string series = {};
};

struct ChartOptions {
  int width = 960, height = 640;  // PNG size in pixels, 320..16384 x 240..16384
  std::string title, y_label = "PSNR, dB (8-bit sRGB)", x_label = "ms per frame (log scale)";
};

// Where each point was drawn, in PNG pixel coordinates (x right, y down), for tests and reports.
// pixel[i] is the centre of point i's marker; the pixel with indices (floor(x), floor(y)) is
// inside the marker (a filled circle of radius kChartMarkerRadiusPx).
struct ChartLayout {
  std::vector<glm::dvec2> pixel;
};

// Marker radius, and the fixed margins between the PNG border and the plot frame, in pixels.
inline constexpr double kChartMarkerRadiusPx = 9.0;
inline constexpr int kChartMarginLeftPx = 96, kChartMarginRightPx = 28;
inline constexpr int kChartMarginTopPx = 44, kChartMarginBottomPx = 72;

// The marker colour of point i (8-bit sRGB): a fixed palette of strong colours, cycled; never
// white, grey or black.
glm::ivec3 chart_marker_color(int i);

// Accuracy (y, linear) against ms per frame (x, log10 axis), one labelled marker per point,
// the Pareto front (points with pareto = true, sorted by x) joined by a line. Writes a PNG of
// exactly width x height through PLplot's pngcairo device, into a temporary sibling renamed
// into place. Fails (Status, message naming the file) on no points, non-finite or non-positive
// ms, non-finite accuracy, a size out of range, or a write failure; on failure no file is left
// behind (an existing `file` is kept unchanged).
//
// Axis ranges: x from min(ms) / 1.5 to max(ms) * 1.5 (widened about its centre to at least one
// decade, so that the axis has a labelled power of ten), y from min(accuracy) - 1 dB to
// max(accuracy) + 1 dB. Thread-safe (PLplot's global state is used under a lock); prints nothing
// on stdout; the output does not depend on the current working directory.
Status write_chart(const std::filesystem::path& file, const std::vector<ChartPoint>& points,
                   const ChartOptions& options, ChartLayout* layout = nullptr);

// The Pareto front: indices of points not dominated (no other point at least as fast and at
// least as accurate, one strictly). Sorted by ms, ties (equal ms and accuracy) by index.
// Points with non-finite or non-positive ms or non-finite accuracy are never on the front and
// dominate nothing. Exact duplicates are both on the front.
std::vector<int> pareto_front(const std::vector<ChartPoint>& points);

}  // namespace vlight::eval
