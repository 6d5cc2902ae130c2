// Light calibration from reflective spheres (calibrate.h).
#include "vlight/capture/calibrate.h"

#include <sys/mman.h>
#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>

#include "vlight/capture/ingest.h"
#include "vlight/interop/lp.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/progress.h"

namespace vlight::capture {
namespace fs = std::filesystem;
using lightfield::Image;

namespace {

constexpr double kRadToDeg = 180.0 / M_PI;
constexpr int kProfiles = 180;  // radial edge profiles per sphere outline

float luminance(const float* p, int channels) {
  return channels >= 3 ? 0.2126f * p[0] + 0.7152f * p[1] + 0.0722f * p[2] : p[0];
}

// A luminance plane: width x height floats.
struct Plane {
  int width = 0, height = 0;
  std::vector<float> v;
  float at(int x, int y) const { return v[size_t(y) * width + x]; }
  // Bilinear at continuous coordinates (pixel (i, j)'s centre is (i + 0.5, j + 0.5)), clamped.
  float sample(double x, double y) const {
    const double fx = std::clamp(x - 0.5, 0.0, double(width - 1));
    const double fy = std::clamp(y - 0.5, 0.0, double(height - 1));
    const int x0 = std::min(int(fx), width - 2 < 0 ? 0 : width - 2);
    const int y0 = std::min(int(fy), height - 2 < 0 ? 0 : height - 2);
    const int x1 = std::min(x0 + 1, width - 1), y1 = std::min(y0 + 1, height - 1);
    const double ax = fx - x0, ay = fy - y0;
    return float((1 - ay) * ((1 - ax) * at(x0, y0) + ax * at(x1, y0)) +
                 ay * ((1 - ax) * at(x0, y1) + ax * at(x1, y1)));
  }
};

Plane luminance_plane(const Image& img) {
  Plane p{img.width, img.height, std::vector<float>(size_t(img.width) * img.height)};
  for (size_t i = 0; i < p.v.size(); ++i) {
    const float y = luminance(&img.pixels[i * img.channels], img.channels);
    p.v[i] = std::isfinite(y) ? std::max(y, 0.0f) : 0.0f;
  }
  return p;
}

// The pixels of a plane of `width` x `height` in the bounding box of the sphere `o`, and a
// pixel around: x0..x1, y0..y1 inclusive.
struct Box {
  int x0, x1, y0, y1;
};
Box sphere_box(const SphereOutline& o, int width, int height) {
  return {std::max(0, int(std::floor(o.center.x - o.radius)) - 1),
          std::min(width - 1, int(std::ceil(o.center.x + o.radius)) + 1),
          std::max(0, int(std::floor(o.center.y - o.radius)) - 1),
          std::min(height - 1, int(std::ceil(o.center.y + o.radius)) + 1)};
}

// The luminance of `img` in the bounding box of the sphere `o` into `plane` (of its size).
void fill_luminance(const Image& img, const SphereOutline& o, Plane* plane) {
  const Box b = sphere_box(o, img.width, img.height);
  for (int j = b.y0; j <= b.y1; ++j)
    for (int i = b.x0; i <= b.x1; ++i) {
      const float y =
          luminance(&img.pixels[(size_t(j) * img.width + i) * img.channels], img.channels);
      plane->v[size_t(j) * img.width + i] = std::isfinite(y) ? std::max(y, 0.0f) : 0.0f;
    }
}

// The same from a kept luminance plane of `plane`'s size.
void fill_luminance(const float* kept, const SphereOutline& o, Plane* plane) {
  const Box b = sphere_box(o, plane->width, plane->height);
  for (int j = b.y0; j <= b.y1; ++j) {
    const size_t at = size_t(j) * plane->width + size_t(b.x0);
    std::copy(kept + at, kept + at + size_t(b.x1 - b.x0 + 1), plane->v.data() + at);
  }
}

// Kasa's algebraic circle fit, then the points farther than 3 robust deviations dropped and
// the fit repeated (twice at most). RMS of the kept points' distances from the circle.
// `pts` keeps the points of the final fit.
bool fit_circle(std::vector<glm::dvec2>* points, SphereOutline* out, double* rms, int* kept) {
  std::vector<glm::dvec2>& pts = *points;
  for (int pass = 0; pass < 3; ++pass) {
    if (pts.size() < 8) return false;
    glm::dmat3 A(0.0);
    glm::dvec3 b(0.0);
    for (const auto& p : pts) {
      const glm::dvec3 row(p.x, p.y, 1.0);
      const double z = -(p.x * p.x + p.y * p.y);
      A += glm::outerProduct(row, row);
      b += row * z;
    }
    if (std::abs(glm::determinant(A)) < 1e-12) return false;
    const glm::dvec3 s = glm::inverse(A) * b;  // x^2 + y^2 + D x + E y + F = 0
    const glm::dvec2 c(-s.x / 2, -s.y / 2);
    const double r2 = c.x * c.x + c.y * c.y - s.z;
    if (!(r2 > 0)) return false;
    out->center = c;
    out->radius = std::sqrt(r2);
    std::vector<double> d;
    for (const auto& p : pts) d.push_back(std::abs(glm::length(p - c) - out->radius));
    std::vector<double> sorted = d;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const double limit = std::max(0.25, 3 * 1.4826 * sorted[sorted.size() / 2]);
    std::vector<glm::dvec2> keep;
    double ss = 0;
    for (size_t i = 0; i < pts.size(); ++i)
      if (d[i] <= limit) keep.push_back(pts[i]), ss += d[i] * d[i];
    *rms = keep.empty() ? 0 : std::sqrt(ss / double(keep.size()));
    *kept = int(keep.size());
    const bool done = keep.size() == pts.size();
    pts = std::move(keep);
    if (done) return true;
  }
  return true;
}

// Sub-pixel edge points of the outline near `guess`: on kProfiles radial lines from its centre,
// the largest luminance step between `from` and `to` times its radius (a parabola through the
// derivative's peak). Profiles without a clear step (under a quarter of the median step) are
// left out.
std::vector<glm::dvec2> edge_points(const Plane& mean, const SphereOutline& guess, double from,
                                    double to) {
  constexpr double kStep = 0.25;
  std::vector<glm::dvec2> pts;
  std::vector<double> strength;
  std::vector<double> prof;
  for (int k = 0; k < kProfiles; ++k) {
    const double a = 2 * M_PI * (k + 0.5) / kProfiles;
    const glm::dvec2 dir(std::cos(a), std::sin(a));
    const int n = std::min(int((to - from) * guess.radius / kStep) + 1, 1 << 16);
    prof.resize(size_t(n));
    for (int i = 0; i < n; ++i) {
      const glm::dvec2 p = guess.center + dir * (from * guess.radius + i * kStep);
      prof[size_t(i)] = mean.sample(p.x, p.y);
    }
    int best = -1;
    double best_g = 0;
    for (int i = 1; i + 1 < n; ++i) {
      const double g = std::abs(prof[size_t(i + 1)] - prof[size_t(i - 1)]);
      if (g > best_g) best_g = g, best = i;
    }
    if (best < 2 || best > n - 3) continue;
    const double gm = std::abs(prof[size_t(best)] - prof[size_t(best - 2)]);
    const double gp = std::abs(prof[size_t(best + 2)] - prof[size_t(best)]);
    const double den = gm - 2 * best_g + gp;
    const double off = den < 0 ? std::clamp(0.5 * (gm - gp) / den, -0.5, 0.5) : 0.0;
    const double r = from * guess.radius + (best + off) * kStep;
    pts.push_back(guess.center + dir * r);
    strength.push_back(best_g);
  }
  if (pts.empty()) return pts;
  std::vector<double> sorted = strength;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
  const double floor = 0.25 * sorted[sorted.size() / 2];
  std::vector<glm::dvec2> kept;
  for (size_t i = 0; i < pts.size(); ++i)
    if (strength[i] >= floor && strength[i] > 0) kept.push_back(pts[i]);
  return kept;
}

// The radius about `center` (between `r0` and `r1`) of the strongest circular edge of one sign:
// Hough gives one circle per centre, and may give the ring of highlights inside a sphere rather
// than its outline; the outline is the edge that is darker (or brighter) inside all round.
double strongest_circle(const Plane& mean, const glm::dvec2& center, double r0, double r1) {
  constexpr int kDirs = 90;
  double best = 0, best_r = 0;
  for (double r = r0; r <= r1; r += 0.5) {
    double sum = 0;
    for (int k = 0; k < kDirs; ++k) {
      const double a = 2 * M_PI * (k + 0.5) / kDirs;
      const glm::dvec2 d(std::cos(a), std::sin(a));
      const glm::dvec2 out = center + d * (r + 1.0), in = center + d * (r - 1.0);
      sum += mean.sample(out.x, out.y) - mean.sample(in.x, in.y);
    }
    if (std::abs(sum) > best) best = std::abs(sum), best_r = r;
  }
  return best_r;
}

// The outline refined from `guess`: edges of the mean image in a wide band, then of the maximum
// in a narrow one. The maximum has no halo: every background pixel is lit unshadowed in some
// photograph, where the mean's edge is widened by the sphere's shadows around it (a bias of a
// few hundredths of a pixel in the radius, centimetres in a near light's position). Its disc
// holds the union of the highlights, which the narrow band keeps out; the mean's narrow band
// is the fallback when the maximum shows no clear outline.
bool refine_outline(const Plane& mean, const Plane& max, SphereOutline guess, SphereFit* fit,
                    std::vector<glm::dvec2>* edges) {
  auto pass = [&](const Plane& image, double from, double to, SphereOutline* o, SphereFit* f,
                  std::vector<glm::dvec2>* e) {
    *e = edge_points(image, *o, from, to);
    double rms = 0;
    int kept = 0;
    if (!fit_circle(e, o, &rms, &kept)) return false;  // e: the edges it kept
    f->outline = *o;
    f->edge_rms_px = rms;
    f->edge_points = kept;
    return true;
  };
  if (!pass(mean, 0.6, 1.4, &guess, fit, edges)) return false;
  SphereOutline o = guess;
  SphereFit f;
  std::vector<glm::dvec2> e;
  if (pass(max, 0.9, 1.1, &o, &f, &e) && f.edge_points >= kProfiles / 2 && f.edge_rms_px < 0.5 &&
      std::abs(o.radius - guess.radius) < 0.05 * guess.radius) {
    *fit = f;
    *edges = std::move(e);
    return true;
  }
  o = guess;
  return pass(mean, 0.85, 1.15, &o, fit, edges);
}

// The symmetric 3x3 matrix's eigenvector of the smallest eigenvalue (Jacobi rotations).
glm::dvec3 smallest_eigenvector(glm::dmat3 a, double* smallest) {
  glm::dmat3 v(1.0);
  for (int sweep = 0; sweep < 32; ++sweep) {
    double off = 0;
    for (int p = 0; p < 3; ++p)
      for (int q = p + 1; q < 3; ++q) off += a[p][q] * a[p][q];
    if (off < 1e-30) break;
    for (int p = 0; p < 3; ++p)
      for (int q = p + 1; q < 3; ++q) {
        if (std::abs(a[p][q]) < 1e-300) continue;
        const double theta = (a[q][q] - a[p][p]) / (2 * a[p][q]);
        const double t = (theta >= 0 ? 1 : -1) / (std::abs(theta) + std::sqrt(theta * theta + 1));
        const double c = 1 / std::sqrt(t * t + 1), s = t * c;
        glm::dmat3 j(1.0);
        j[p][p] = c, j[q][q] = c, j[q][p] = s, j[p][q] = -s;  // glm: j[col][row]
        a = glm::transpose(j) * a * j;
        v = v * j;
      }
  }
  int k = 0;
  for (int i = 1; i < 3; ++i)
    if (a[i][i] < a[k][k]) k = i;
  *smallest = a[k][k];
  return glm::normalize(v[k]);
}

// What calibrate knows of one sphere in 3-D (with a camera): its centre and radius in the rig
// frame, metres (radius 1 and the centre at 1 / sin(alpha) when the radius is not known:
// directions do not depend on the scale).
struct Sphere3 {
  glm::dvec3 center{0.0};
  double radius = 1;
};

// The cone of camera rays tangent to the sphere through the outline's edge points: unit axis c
// and half-angle alpha with u . c = cos(alpha) for every edge ray u, in the least-squares sense
// u . w = 1, w = c / cos(alpha).
bool fit_cone(const lightfield::Camera& camera, const std::vector<glm::dvec2>& edges,
              double radius_m, Sphere3* out) {
  glm::dmat3 A(0.0);
  glm::dvec3 b(0.0);
  for (const auto& e : edges) {
    const glm::dvec3 u = camera.ray_direction_rig(e.x, e.y);
    A += glm::outerProduct(u, u);
    b += u;
  }
  if (edges.size() < 8 || std::abs(glm::determinant(A)) < 1e-18) return false;
  const glm::dvec3 w = glm::inverse(A) * b;
  const double len = glm::length(w);
  if (!(len > 1)) return false;
  const double cos_a = 1 / len, sin_a = std::sqrt(1 - cos_a * cos_a);
  const double r = radius_m > 0 ? radius_m : 1.0;
  out->radius = r;
  out->center = camera.center_rig() + (w / len) * (r / sin_a);
  return true;
}

struct Highlight {
  glm::dvec2 at{0.0};
  int pixels = 0;       // above the threshold, in its blob
  double contrast = 0;  // peak / median of the disc
  std::string problem;  // empty: found
};

Highlight fail_with(std::string problem) {
  Highlight h;
  h.problem = std::move(problem);
  return h;
}

// The highlight on the sphere `o` in `y`: the centroid of the pixels above half the way from
// the disc's median to its maximum, weighted by their excess, in the largest blob.
Highlight find_highlight(const Plane& y, const SphereOutline& o) {
  Highlight h;
  const double r = 0.95 * o.radius;
  const int x0 = std::max(0, int(std::floor(o.center.x - r))),
            x1 = std::min(y.width - 1, int(std::ceil(o.center.x + r)));
  const int y0 = std::max(0, int(std::floor(o.center.y - r))),
            y1 = std::min(y.height - 1, int(std::ceil(o.center.y + r)));
  const int bw = x1 - x0 + 1, bh = y1 - y0 + 1;
  if (bw < 3 || bh < 3) return fail_with("the sphere is outside the photograph");
  std::vector<char> inside(size_t(bw) * bh, 0);
  std::vector<float> values;
  float peak = 0;
  for (int j = y0; j <= y1; ++j)
    for (int i = x0; i <= x1; ++i) {
      const double dx = i + 0.5 - o.center.x, dy = j + 0.5 - o.center.y;
      if (dx * dx + dy * dy > r * r) continue;
      inside[size_t(j - y0) * bw + (i - x0)] = 1;
      values.push_back(y.at(i, j));
      peak = std::max(peak, y.at(i, j));
    }
  if (values.size() < 16) return fail_with("the sphere is too small");
  std::nth_element(values.begin(), values.begin() + values.size() / 2, values.end());
  const float median = values[values.size() / 2];
  if (!(peak > 1e-6f) || peak < 4 * median) return fail_with("no highlight");
  const float threshold = median + 0.5f * (peak - median);
  // Saturated: many pixels at the peak value itself (a clipped photograph).
  int at_peak = 0;
  for (int j = y0; j <= y1; ++j)
    for (int i = x0; i <= x1; ++i)
      if (inside[size_t(j - y0) * bw + (i - x0)] && y.at(i, j) >= 0.998f * peak) ++at_peak;
  if (size_t(at_peak) > std::max<size_t>(25, values.size() / 100))
    return fail_with("the highlight is saturated over " + std::to_string(at_peak) + " pixels");
  // Blobs above the threshold (8-connected), by their weighted mass.
  std::vector<int> label(size_t(bw) * bh, -1);
  struct Blob {
    double mass = 0, sx = 0, sy = 0;
    int pixels = 0;
  };
  std::vector<Blob> blobs;
  std::vector<int> stack;
  for (int j = 0; j < bh; ++j)
    for (int i = 0; i < bw; ++i) {
      const size_t k = size_t(j) * bw + i;
      if (!inside[k] || label[k] >= 0 || y.at(x0 + i, y0 + j) < threshold) continue;
      Blob b;
      label[k] = int(blobs.size());
      stack.assign(1, int(k));
      while (!stack.empty()) {
        const int cur = stack.back();
        stack.pop_back();
        const int ci = cur % bw, cj = cur / bw;
        const double w = y.at(x0 + ci, y0 + cj) - threshold;
        b.mass += w, b.sx += w * (x0 + ci + 0.5), b.sy += w * (y0 + cj + 0.5), ++b.pixels;
        for (int dj = -1; dj <= 1; ++dj)
          for (int di = -1; di <= 1; ++di) {
            const int ni = ci + di, nj = cj + dj;
            if (ni < 0 || nj < 0 || ni >= bw || nj >= bh) continue;
            const size_t nk = size_t(nj) * bw + ni;
            if (!inside[nk] || label[nk] >= 0 || y.at(x0 + ni, y0 + nj) < threshold) continue;
            label[nk] = label[k];
            stack.push_back(int(nk));
          }
      }
      blobs.push_back(b);
    }
  if (blobs.empty()) return fail_with("no highlight");
  std::sort(blobs.begin(), blobs.end(),
            [](const Blob& a, const Blob& b) { return a.mass > b.mass; });
  if (blobs.size() > 1 && blobs[1].mass > 0.25 * blobs[0].mass)
    return fail_with("two highlights (ambiguous)");
  if (!(blobs[0].mass > 0)) return fail_with("no highlight");
  h.at = {blobs[0].sx / blobs[0].mass, blobs[0].sy / blobs[0].mass};
  h.pixels = blobs[0].pixels;
  h.contrast = median > 0 ? peak / median : 1e9;
  // Refined: the peak of a quadratic fitted to the logarithm of the excess over the median near
  // the centroid (a specular lobe, or a blurred point, is close to a Gaussian there: its peak is
  // the mirror point, where a thresholded centroid is pulled by the lobe's asymmetry and by
  // sampling). A clipped top (several pixels at the peak) keeps the centroid.
  if (at_peak <= 2) {
    const double span = 3.0;
    double M[6][6] = {}, v[6] = {};
    int n = 0;
    const float floor = 0.1f * (peak - median);
    for (int j = int(h.at.y - span); j <= int(h.at.y + span); ++j)
      for (int i = int(h.at.x - span); i <= int(h.at.x + span); ++i) {
        if (i < x0 || j < y0 || i > x1 || j > y1 || !inside[size_t(j - y0) * bw + (i - x0)])
          continue;
        const float e = y.at(i, j) - median;
        if (e < floor) continue;
        const double dx = i + 0.5 - h.at.x, dy = j + 0.5 - h.at.y, w = double(e) * e;
        const double row[6] = {1, dx, dy, dx * dx, dx * dy, dy * dy};
        for (int a = 0; a < 6; ++a) {
          for (int b = 0; b < 6; ++b) M[a][b] += w * row[a] * row[b];
          v[a] += w * row[a] * std::log(double(e));
        }
        ++n;
      }
    // Gaussian elimination with partial pivoting.
    bool ok = n >= 9;
    for (int c = 0; c < 6 && ok; ++c) {
      int piv = c;
      for (int r2 = c + 1; r2 < 6; ++r2)
        if (std::abs(M[r2][c]) > std::abs(M[piv][c])) piv = r2;
      if (std::abs(M[piv][c]) < 1e-12) {
        ok = false;
        break;
      }
      std::swap(M[c], M[piv]);
      std::swap(v[c], v[piv]);
      for (int r2 = c + 1; r2 < 6; ++r2) {
        const double f = M[r2][c] / M[c][c];
        for (int k = c; k < 6; ++k) M[r2][k] -= f * M[c][k];
        v[r2] -= f * v[c];
      }
    }
    double q[6] = {};
    for (int c = 5; c >= 0 && ok; --c) {
      double t = v[c];
      for (int k = c + 1; k < 6; ++k) t -= M[c][k] * q[k];
      q[c] = t / M[c][c];
    }
    // z = q0 + q1 x + q2 y + q3 x^2 + q4 x y + q5 y^2: a peak where the gradient is 0.
    const double a = 2 * q[3], b = q[4], c = 2 * q[5], det = a * c - b * b;
    if (ok && a < 0 && det > 0) {
      const glm::dvec2 d((-q[1] * c + q[2] * b) / det, (-q[2] * a + q[1] * b) / det);
      if (glm::length(d) < 1.5) h.at += d;
    }
  }
  return h;
}

// The light direction (rig frame, towards the light) reflected at the highlight, and the
// reflection point P (rig frame; metric with a metric sphere).
glm::dvec3 reflect_at(const lightfield::Camera* camera, const Sphere3& s, const SphereOutline& o,
                      const glm::dvec2& h, glm::dvec3* P) {
  if (!camera) {  // orthographic, camera frame = rig frame
    const double nx = (h.x - o.center.x) / o.radius, ny = (h.y - o.center.y) / o.radius;
    const double q = std::min(nx * nx + ny * ny, 1.0);
    const glm::dvec3 n(nx, ny, -std::sqrt(1 - q)), v(0, 0, -1);
    *P = glm::dvec3(0.0);
    return glm::normalize(2 * glm::dot(n, v) * n - v);
  }
  const glm::dvec3 O = camera->center_rig(), u = camera->ray_direction_rig(h.x, h.y);
  const glm::dvec3 oc = s.center - O;
  const double b = glm::dot(u, oc);
  const double disc = std::max(0.0, b * b - (glm::dot(oc, oc) - s.radius * s.radius));
  *P = O + (b - std::sqrt(disc)) * u;
  const glm::dvec3 n = glm::normalize(*P - s.center), v = -u;
  return glm::normalize(2 * glm::dot(n, v) * n - v);
}

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

double angle_deg(const glm::dvec3& a, const glm::dvec3& b) {
  return std::atan2(glm::length(glm::cross(a, b)), glm::dot(a, b)) * kRadToDeg;
}

// Memory for a large buffer written once (the kept survey): an anonymous mapping, 2 MB
// aligned, in huge pages where the kernel gives them (madvise), so that writing it faults once
// per 2 MB rather than per 4 KB page (130,000 faults for 64 photographs at 1920 x 1080: a
// tenth of a run, as much again as writing it). Null data() when it cannot be had.
class HugePages {
 public:
  explicit HugePages(size_t bytes) {
    if (bytes == 0) return;
    size_ = (bytes + kHuge - 1) / kHuge * kHuge + kHuge;  // room to align
    void* p = ::mmap(nullptr, size_, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
    if (p == MAP_FAILED) return;
    base_ = p;
    data_ = reinterpret_cast<void*>((reinterpret_cast<uintptr_t>(p) + kHuge - 1) / kHuge * kHuge);
    ::madvise(data_, size_ - kHuge, MADV_HUGEPAGE);  // advice: 4 KB pages when it is not taken
  }
  ~HugePages() {
    if (base_) ::munmap(base_, size_);
  }
  HugePages(const HugePages&) = delete;
  HugePages& operator=(const HugePages&) = delete;
  void* data() const { return data_; }

 private:
  static constexpr size_t kHuge = size_t(2) << 20;
  void* base_ = nullptr;
  void* data_ = nullptr;
  size_t size_ = 0;
};

// progress.advance() at the end of a photograph's work, once its storage is done with (an
// advance may run a caller's callback, which may run parallel work on this thread and so take
// up another photograph into the same storage).
struct AdvanceAtEnd {
  Progress& progress;
  ~AdvanceAtEnd() { progress.advance(); }
};

// Where a photograph read from a file goes: one per thread, reused from photograph to photograph
// (at 1920 x 1080 a fresh 25 MB image and its file's bytes, page-faulted in and zeroed, cost a
// third of the time per photograph). The loops that use them call nothing parallel (progress
// advances at the end: AdvanceAtEnd), so a thread never takes up another photograph while one
// is in its storage.
struct PhotoStorage {
  Image image;
  std::vector<char> file_bytes;
};

// Photograph i: read into `storage` (files), or the caller's own image (memory), not copied.
using Loader = std::function<Expected<const Image*>(size_t i, PhotoStorage* storage)>;

// Finds the calibration spheres: Hough circles in the mean image, each refined from its edges,
// kept when its outline is clear and the photographs' maximum shows a sharp highlight in it.
Expected<std::vector<SphereFit>> find_spheres(const Plane& mean, const Plane& max,
                                              const std::vector<Plane>& samples, int limit,
                                              std::vector<std::vector<glm::dvec2>>* edges) {
  std::vector<float> sorted = mean.v;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() * 99 / 100, sorted.end());
  const float scale =
      sorted[sorted.size() * 99 / 100] > 0 ? 255.0f / sorted[sorted.size() * 99 / 100] : 1;
  cv::Mat img8(mean.height, mean.width, CV_8UC1);
  for (int j = 0; j < mean.height; ++j)
    for (int i = 0; i < mean.width; ++i)
      img8.at<uint8_t>(j, i) = uint8_t(std::clamp(mean.at(i, j) * scale, 0.0f, 255.0f));
  cv::GaussianBlur(img8, img8, cv::Size(5, 5), 1.2);
  std::vector<cv::Vec3f> circles;
  const int side = std::min(mean.width, mean.height);
  cv::HoughCircles(img8, circles, cv::HOUGH_GRADIENT, 1.0, std::max(8, side / 16), 80, 18,
                   std::max(6, side / 60), side / 3);
  std::vector<SphereFit> found;
  for (const cv::Vec3f& c : circles) {
    if (int(found.size()) >= limit || found.size() >= 32) break;
    // Hough's radius, and the strongest circular edge about its centre: each refined, the
    // clearer outline kept (the larger when both are clear: an outline holds its highlights).
    SphereFit fit;
    std::vector<glm::dvec2> e;
    const glm::dvec2 center(c[0], c[1]);
    bool any = false;
    for (double r : {double(c[2]), strongest_circle(mean, center, std::max(4.0, 0.5 * c[2]),
                                                    std::min(double(side) / 2, 4.0 * c[2]))}) {
      SphereFit f;
      std::vector<glm::dvec2> fe;
      if (!(r > 0) || !refine_outline(mean, max, {center, r}, &f, &fe)) continue;
      const bool clear = f.edge_points >= kProfiles * 2 / 5 && f.edge_rms_px <= 0.5;
      const bool was_clear = any && fit.edge_points >= kProfiles * 2 / 5 && fit.edge_rms_px <= 0.5;
      if (!any || (clear && (!was_clear || f.outline.radius > fit.outline.radius))) {
        fit = f, e = std::move(fe), any = true;
      }
    }
    if (!any) continue;
    const SphereOutline& o = fit.outline;
    if (std::getenv("VLIGHT_CALIBRATE_DEBUG"))
      std::fprintf(stderr,
                   "candidate (%.1f, %.1f) r %.1f -> (%.2f, %.2f) r %.2f, %d edges, rms %.3f\n",
                   c[0], c[1], c[2], fit.outline.center.x, fit.outline.center.y, fit.outline.radius,
                   fit.edge_points, fit.edge_rms_px);
    if (fit.edge_points < kProfiles * 2 / 5 || fit.edge_rms_px > 0.5) continue;  // no clear edge
    bool duplicate = false;
    for (const auto& f : found)
      duplicate = duplicate || glm::length(f.outline.center - o.center) < f.outline.radius;
    if (duplicate) continue;
    // A calibration sphere mirrors every light: the maximum over the photographs holds sharp
    // highlights far above its dark surface.
    std::vector<float> disc;
    float peak = 0;
    for (int j = std::max(0, int(o.center.y - o.radius));
         j < std::min(max.height, int(o.center.y + o.radius)); ++j)
      for (int i = std::max(0, int(o.center.x - o.radius));
           i < std::min(max.width, int(o.center.x + o.radius)); ++i) {
        const double dx = i + 0.5 - o.center.x, dy = j + 0.5 - o.center.y;
        if (dx * dx + dy * dy > 0.9 * 0.9 * o.radius * o.radius) continue;
        disc.push_back(max.at(i, j));
        peak = std::max(peak, max.at(i, j));
      }
    if (disc.empty()) continue;
    // Its dark surface (the 10th percentile: a dome's highlights may cover much of the disc)
    // against its brightest highlight; a diffuse or broadly glossy object is lit all over.
    std::nth_element(disc.begin(), disc.begin() + disc.size() / 10, disc.end());
    if (!(peak > 20 * disc[disc.size() / 10])) continue;
    // ... and a mirror's highlights are small: in most sample photographs, a highlight whose
    // half-peak blob is a disc of at most an eighth of the sphere's radius (a broadly glossy
    // object's is wider).
    int sharp = 0;
    for (const Plane& p : samples) {
      const Highlight h = find_highlight(p, o);
      if (h.problem.empty() && std::sqrt(h.pixels / M_PI) <= o.radius / 8) ++sharp;
    }
    if (2 * sharp <= int(samples.size())) continue;
    found.push_back(fit);
    edges->push_back(e);
  }
  if (found.empty())
    return Error{
        "no sphere found (no clear circular outline with sharp highlights in the "
        "photographs' mean and maximum): give --sphere CX,CY,R"};
  // Left to right: a stable order.
  std::vector<size_t> order(found.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return found[a].outline.center.x < found[b].outline.center.x;
  });
  std::vector<SphereFit> out;
  std::vector<std::vector<glm::dvec2>> e;
  for (size_t i : order) out.push_back(found[i]), e.push_back((*edges)[i]);
  *edges = std::move(e);
  return out;
}

// Photograph i's size from its header, without decoding it.
using Sizer = std::function<Expected<std::pair<int, int>>(size_t i)>;

Expected<Calibration> run(size_t count, const std::vector<std::string>& names, const Loader& load,
                          const Sizer& size_of, const CalibrateOptions& o) {
  if (count == 0) return Error{"no photographs"};
  if (o.sphere_radius_m < 0 || !std::isfinite(o.sphere_radius_m))
    return Error{"sphere-radius: must be a length in metres (> 0)"};
  Calibration cal;
  std::mutex mutex;
  std::vector<RejectedPhoto> rejected;
  std::vector<char> bad(count, 0);
  auto reject = [&](size_t i, const std::string& why) {
    std::lock_guard<std::mutex> lock(mutex);
    bad[i] = 1;
    rejected.push_back({names[i], why});
  };
  // The first failure in name order is the one reported (whichever thread meets it first), and
  // the work still queued stops.
  Status failure;
  std::atomic<size_t> failed_at{count};  // photographs after it need not be read
  auto fail = [&](size_t i, const Error& e) {
    std::lock_guard<std::mutex> lock(mutex);
    if (i < failed_at) failed_at = i, failure = e;
  };

  // The photographs' size: the first's; with skip_bad, the size most of them have (a
  // photograph of another size, or unreadable, is then left out wherever it sorts).
  size_t first_index = 0;
  std::optional<std::pair<int, int>> reference;
  if (o.skip_bad) {
    std::vector<std::optional<std::pair<int, int>>> sizes(count);
    tbb::parallel_for(size_t(0), count, [&](size_t i) {
      if (auto sz = size_of(i)) sizes[i] = *sz;
    });
    std::map<std::pair<int, int>, size_t> votes;
    for (const auto& sz : sizes)
      if (sz) ++votes[*sz];
    size_t best = 0;
    for (const auto& sz : sizes)  // ties: the size that comes first
      if (sz && votes[*sz] > best) best = votes[*sz], reference = *sz;
    if (!reference) return Error{names[0] + ": no photograph is readable"};
    while (!sizes[first_index] || *sizes[first_index] != *reference) ++first_index;
  }
  PhotoStorage first_storage;
  const Image* first = nullptr;
  for (; first_index < count && !first; ++first_index) {
    auto read = load(first_index, &first_storage);
    if (read && (!reference ||
                 ((*read)->width == reference->first && (*read)->height == reference->second))) {
      first = *read;
      break;
    }
    if (!o.skip_bad) return read ? Error{"unreachable"} : read.error();
    reject(first_index, read ? "not of the photographs' size" : read.message());
  }
  if (!first) return Error{"no usable photograph"};
  cal.width = first->width;
  cal.height = first->height;
  const std::string size_name = o.skip_bad ? "the photographs' " : "the first photograph's ";
  // Photograph i (the first is kept: it is read once).
  auto photo = [&](size_t i, PhotoStorage* storage) -> Expected<const Image*> {
    return i == first_index ? Expected<const Image*>(first) : load(i, storage);
  };
  const int W = cal.width, H = cal.height;

  // Pass 1, the survey: the mean (RGB) and the maximum (luminance) of up to kSurvey photographs
  // evenly spaced (all when there are few), where the spheres are found: a photograph is then
  // read about once, not twice, and the spheres need no more.
  constexpr size_t kSurvey = 64;
  std::vector<size_t> survey;
  for (size_t k = 0; k < std::min(count, kSurvey); ++k)
    survey.push_back(count <= kSurvey ? k : k * (count - 1) / (kSurvey - 1));
  struct Sums {
    std::vector<float> rgb;
    std::vector<float> max;
    int n = 0;
  };
  auto same_size = [&](size_t i, const Image& img) -> bool {
    if (img.width == W && img.height == H) return true;
    const std::string why = std::to_string(img.width) + "x" + std::to_string(img.height) +
                            ", not " + size_name + std::to_string(W) + "x" + std::to_string(H);
    if (o.skip_bad)
      reject(i, why);
    else
      fail(i, make_error(names[i], "", why));
    return false;
  };
  // Each thread holds accumulators of the photographs' size and a photograph: as many threads
  // as fit in 4 GiB.
  // (Sums 16 bytes a pixel, MeanSums 12, the luminance plane 4, the photograph and its file's
  // bytes about 20 for half-float RGB.)
  const size_t per_thread = size_t(W) * H * 52;
  tbb::task_arena arena(
      int(std::clamp<size_t>((size_t(4) << 30) / std::max<size_t>(per_thread, 1), 1,
                             size_t(tbb::this_task_arena::max_concurrency()))));
  // Photograph i, read and of the photographs' size; null when it is rejected or the run fails.
  tbb::enumerable_thread_specific<PhotoStorage> storages;
  auto usable = [&](size_t i, PhotoStorage* storage) -> const Image* {
    Expected<const Image*> img = photo(i, storage);
    if (!img) {
      if (o.skip_bad)
        reject(i, img.message());
      else
        fail(i, img.error());
      return nullptr;
    }
    return same_size(i, **img) ? *img : nullptr;
  };
  // The survey's luminance is kept for pass 2 (which then reads only the other photographs) when
  // it fits in 1 GiB; else pass 2 reads the surveyed photographs again.
  const size_t survey_bytes = survey.size() * size_t(W) * H * sizeof(float);
  HugePages survey_memory(survey_bytes <= (size_t(1) << 30) ? survey_bytes : 0);
  const bool keep_survey = survey_memory.data() != nullptr;
  std::vector<float*> survey_luminance(survey.size(), nullptr);  // set once written
  std::vector<int> survey_slot(count, -1);
  if (keep_survey)
    for (size_t si = 0; si < survey.size(); ++si) survey_slot[survey[si]] = int(si);
  tbb::combinable<Sums> sums([&] {
    Sums s;
    s.rgb.assign(size_t(W) * H * 3, 0.0f);
    s.max.assign(size_t(W) * H, 0.0f);
    return s;
  });
  {
    Progress progress("calibrate: spheres", int64_t(survey.size()), o.progress);
    arena.execute([&] {
      tbb::parallel_for(size_t(0), survey.size(), [&](size_t si) {
        const size_t i = survey[si];
        const AdvanceAtEnd advance{progress};
        if (i > failed_at || bad[i]) return;
        const Image* img = usable(i, &storages.local());
        if (!img) return;
        float* kept = nullptr;
        if (keep_survey)  // every value is written below
          kept = survey_luminance[si] =
              static_cast<float*>(survey_memory.data()) + si * size_t(W) * H;
        Sums& s = sums.local();
        ++s.n;
        const int c = img->channels;
        for (int y = 0; y < H; ++y) {
          const size_t row = size_t(y) * W;
          const float* pixels = img->pixels.data() + row * c;
          for (int x = 0; x < W; ++x) {
            const float* px = pixels + size_t(x) * c;
            const size_t p = row + size_t(x);
            for (int k = 0; k < 3; ++k) {
              const float v = px[std::min(k, c - 1)];
              s.rgb[p * 3 + k] += std::isfinite(v) ? v : 0.0f;
            }
            const float lum = luminance(px, c);
            const float clean = std::isfinite(lum) ? std::max(lum, 0.0f) : 0.0f;
            s.max[p] = std::max(s.max[p], clean);
            if (kept) kept[p] = clean;
          }
        }
      });
    });
  }
  if (!failure) return failure.error();
  Sums total;
  total.rgb.assign(size_t(W) * H * 3, 0.0);
  total.max.assign(size_t(W) * H, 0.0f);
  sums.combine_each([&](const Sums& s) {
    for (size_t p = 0; p < total.rgb.size(); ++p) total.rgb[p] += s.rgb[p];
    for (size_t p = 0; p < total.max.size(); ++p) total.max[p] = std::max(total.max[p], s.max[p]);
    total.n += s.n;
  });
  if (total.n == 0) return Error{"no usable photograph"};
  Image survey_mean(W, H, 3);
  for (size_t p = 0; p < total.rgb.size(); ++p)
    survey_mean.pixels[p] = float(total.rgb[p] / total.n);
  const Plane mean = luminance_plane(survey_mean);
  const Plane max{W, H, std::move(total.max)};

  // The spheres.
  std::vector<std::vector<glm::dvec2>> edges;
  if (o.spheres.empty()) {
    std::vector<Plane> samples;  // a few photographs, to see their highlights' sizes
    for (size_t i :
         {survey[0], survey[survey.size() / 3], survey[2 * survey.size() / 3], survey.back()}) {
      if (bad[i] || (!samples.empty() && i == 0)) continue;
      auto img = photo(i, &storages.local());
      if (img && (*img)->width == W && (*img)->height == H)
        samples.push_back(luminance_plane(**img));
    }
    auto found = find_spheres(mean, max, samples, std::max(1, o.max_spheres), &edges);
    if (!found) return found.error();
    cal.spheres = std::move(*found);
  } else {
    for (size_t k = 0; k < o.spheres.size(); ++k) {
      const SphereOutline& g = o.spheres[k];
      const std::string name = "sphere " + std::to_string(k + 1);
      if (!(g.radius >= 4) || !(g.radius <= std::min(W, H) / 2.0))
        return Error{name + ": a radius of 4 pixels to half the photograph's side"};
      if (!(g.center.x - g.radius >= 1) || !(g.center.y - g.radius >= 1) ||
          !(g.center.x + g.radius <= W - 1) || !(g.center.y + g.radius <= H - 1)) {
        char msg[160];
        std::snprintf(msg, sizeof msg,
                      "%s at (%.1f, %.1f): touches the photograph's edge (its "
                      "outline is cut)",
                      name.c_str(), g.center.x, g.center.y);
        return Error{msg};
      }
      SphereFit fit;
      std::vector<glm::dvec2> e;
      const bool refined = refine_outline(mean, max, g, &fit, &e);
      // The outline found must be the one given, give or take a fifth of its radius.
      if (!refined || glm::length(fit.outline.center - g.center) > 0.2 * g.radius ||
          std::abs(fit.outline.radius - g.radius) > 0.2 * g.radius || fit.outline.radius < 4 ||
          fit.edge_points < kProfiles * 2 / 5 || fit.edge_rms_px > 0.5) {
        char msg[160];
        std::snprintf(msg, sizeof msg, "%s: no clear outline near (%.1f, %.1f) radius %.1f",
                      name.c_str(), g.center.x, g.center.y, g.radius);
        return Error{msg};
      }
      cal.spheres.push_back(fit);
      edges.push_back(e);
    }
  }
  for (size_t k = 0; k < cal.spheres.size(); ++k) {
    const SphereOutline& s = cal.spheres[k].outline;
    if (s.center.x - s.radius < 1 || s.center.y - s.radius < 1 || s.center.x + s.radius > W - 1 ||
        s.center.y + s.radius > H - 1)
      return Error{"sphere " + std::to_string(k + 1) + " at (" + std::to_string(int(s.center.x)) +
                   ", " + std::to_string(int(s.center.y)) +
                   "): touches the photograph's edge (its outline is cut)"};
  }
  std::vector<Sphere3> spheres3(cal.spheres.size());
  const lightfield::Camera* camera = o.camera ? &*o.camera : nullptr;
  if (camera) {
    if (camera->width != W || camera->height != H)
      return Error{"camera: " + std::to_string(camera->width) + "x" +
                   std::to_string(camera->height) + ", the photographs are " + std::to_string(W) +
                   "x" + std::to_string(H)};
    for (size_t k = 0; k < cal.spheres.size(); ++k) {
      if (!fit_cone(*camera, edges[k], o.sphere_radius_m, &spheres3[k]))
        return Error{"sphere " + std::to_string(k + 1) + ": its outline fits no sphere"};
      if (o.sphere_radius_m > 0) cal.spheres[k].center_rig = spheres3[k].center;
    }
  }
  const bool positions = camera && o.sphere_radius_m > 0 && cal.spheres.size() >= 2;

  // Pass 2: each photograph's highlights, direction and position.
  std::vector<std::optional<CalibratedLight>> lights(count);
  tbb::enumerable_thread_specific<Plane> planes;
  struct MeanSums {
    std::vector<float> rgb;
    int n = 0;
  };
  tbb::combinable<MeanSums> mean_sums([&] {
    return MeanSums{std::vector<float>(size_t(W) * H * 3, 0.0f), 0};
  });
  {
    Progress progress("calibrate: highlights", int64_t(count), o.progress);
    arena.execute([&] {
      tbb::parallel_for(size_t(0), count, [&](size_t i) {
        const AdvanceAtEnd advance{progress};
        if (i > failed_at || bad[i]) return;
        const Plane* y = nullptr;
        Plane& local = planes.local();
        if (local.v.empty()) local = Plane{W, H, std::vector<float>(size_t(W) * H)};
        const float* kept =
            survey_slot[i] >= 0 ? survey_luminance[size_t(survey_slot[i])] : nullptr;
        if (kept) {  // surveyed: its luminance is at hand, its mean counted
          for (const SphereFit& sf : cal.spheres) fill_luminance(kept, sf.outline, &local);
          y = &local;
        } else {
          const Image* img = usable(i, &storages.local());
          if (!img) return;
          {  // the mean of every photograph, for the check drawing
            MeanSums& m = mean_sums.local();
            ++m.n;
            const int c = img->channels;
            const float* pixels = img->pixels.data();
            for (size_t p = 0; p < size_t(W) * H; ++p)
              for (int k = 0; k < 3; ++k) {
                const float v = pixels[p * c + std::min(k, c - 1)];
                m.rgb[p * 3 + k] += std::isfinite(v) ? v : 0.0f;
              }
          }
          // The luminance around the spheres only, into this thread's plane.
          for (const SphereFit& sf : cal.spheres) fill_luminance(*img, sf.outline, &local);
          y = &local;
        }
        CalibratedLight light;
        light.file = names[i];
        glm::dvec3 sum(0.0);
        std::vector<glm::dvec3> dirs, points;
        std::string first_problem;
        for (size_t k = 0; k < cal.spheres.size(); ++k) {
          const Highlight h = find_highlight(*y, cal.spheres[k].outline);
          if (!h.problem.empty()) {  // this sphere gives nothing; the others may
            if (first_problem.empty())
              first_problem = "sphere " + std::to_string(k + 1) + ": " + h.problem;
            light.highlights.push_back(std::nullopt);
            light.highlight_pixels.push_back(0);
            continue;
          }
          light.highlights.push_back(h.at);
          light.highlight_pixels.push_back(h.pixels);
          glm::dvec3 P;
          const glm::dvec3 L = reflect_at(camera, spheres3[k], cal.spheres[k].outline, h.at, &P);
          dirs.push_back(L);
          points.push_back(P);
          sum += L;
        }
        // A direction needs one sphere's highlight; a position two.
        if (dirs.size() < (positions ? size_t(2) : size_t(1))) {
          const std::string why =
              dirs.empty() ? first_problem : first_problem + " (a position needs two spheres)";
          if (o.skip_bad)
            reject(i, why);
          else
            fail(i, make_error(names[i], "", why));
          return;
        }
        light.direction = glm::normalize(sum);
        for (size_t a = 0; a < dirs.size(); ++a)
          for (size_t b = a + 1; b < dirs.size(); ++b)
            light.direction_spread_deg =
                std::max(light.direction_spread_deg, angle_deg(dirs[a], dirs[b]));
        if (positions) {
          // Least squares: the point nearest every ray P + s L.
          glm::dmat3 A(0.0);
          glm::dvec3 b(0.0);
          for (size_t k = 0; k < dirs.size(); ++k) {
            const glm::dmat3 M = glm::dmat3(1.0) - glm::outerProduct(dirs[k], dirs[k]);
            A += M;
            b += M * points[k];
          }
          double spread = 0;
          for (size_t a = 0; a < dirs.size(); ++a)
            for (size_t c = a + 1; c < dirs.size(); ++c)
              spread = std::max(spread, angle_deg(dirs[a], dirs[c]));
          if (spread < 0.5) {
            const std::string why = "the spheres' reflected rays are parallel (" +
                                    std::to_string(spread) + " degrees apart): no position";
            if (o.skip_bad)
              reject(i, why);
            else
              fail(i, make_error(names[i], "", why));
            return;
          }
          const glm::dvec3 X = glm::inverse(A) * b;
          double ss = 0;
          for (size_t k = 0; k < dirs.size(); ++k) {
            const glm::dvec3 d =
                (glm::dmat3(1.0) - glm::outerProduct(dirs[k], dirs[k])) * (X - points[k]);
            ss += glm::dot(d, d);
          }
          light.position = X;
          light.residual_m = std::sqrt(ss / double(dirs.size()));
        }
        lights[i] = std::move(light);
      });
    });
  }
  if (!failure) return failure.error();
  {
    // The survey's sums (kept: its photographs were not read again), and pass 2's.
    std::vector<double> sum(size_t(W) * H * 3, 0.0);
    int n = 0;
    if (keep_survey) {
      for (size_t p = 0; p < sum.size(); ++p) sum[p] = total.rgb[p];
      n = total.n;
    }
    mean_sums.combine_each([&](const MeanSums& m) {
      for (size_t p = 0; p < sum.size(); ++p) sum[p] += m.rgb[p];
      n += m.n;
    });
    cal.mean = Image(W, H, 3);
    for (size_t p = 0; p < sum.size(); ++p) cal.mean.pixels[p] = n ? float(sum[p] / n) : 0.0f;
  }
  // A highlight of another size than the sphere's usual one is not the light's mirror image: a
  // sphere partly in shadow (the mirror point dark, a lit rim or terminator found instead).
  for (size_t k = 0; k < cal.spheres.size(); ++k) {
    std::vector<double> sizes;
    for (const auto& l : lights)
      if (l && l->highlights[k]) sizes.push_back(l->highlight_pixels[k]);
    if (sizes.size() < 5) continue;
    const double typical = median(sizes);
    for (size_t i = 0; i < count; ++i) {
      if (!lights[i] || !lights[i]->highlights[k]) continue;
      const int px = lights[i]->highlight_pixels[k];
      if (px <= 2.5 * typical && px >= typical / 2.5) continue;
      const std::string why = "sphere " + std::to_string(k + 1) + ": the highlight covers " +
                              std::to_string(px) + " pixels, where it typically covers " +
                              std::to_string(int(std::lround(typical))) +
                              " (the sphere partly shadowed, or not the light's mirror image)";
      if (!o.skip_bad) return make_error(names[i], "", why);
      rejected.push_back({names[i], why});
      lights[i].reset();
    }
  }
  for (auto& l : lights)
    if (l) cal.lights.push_back(std::move(*l));
  std::sort(rejected.begin(), rejected.end(),
            [](const RejectedPhoto& a, const RejectedPhoto& b) { return a.file < b.file; });
  cal.rejected = std::move(rejected);
  if (cal.lights.empty())
    return Error{"no photograph gave a light (" + cal.rejected.front().file + ": " +
                 cal.rejected.front().reason + ")"};

  // Whether the positions lie on a plane.
  if (positions && cal.lights.size() >= 3) {
    glm::dvec3 c(0.0);
    for (const auto& l : cal.lights) c += *l.position;
    c /= double(cal.lights.size());
    glm::dmat3 cov(0.0);
    for (const auto& l : cal.lights) cov += glm::outerProduct(*l.position - c, *l.position - c);
    double smallest = 0;
    PlaneFit plane;
    plane.normal = smallest_eigenvector(cov, &smallest);
    if (plane.normal.z < 0) plane.normal = -plane.normal;
    plane.distance_m = glm::dot(plane.normal, c);
    double ss = 0;
    for (const auto& l : cal.lights) {
      const double d = std::abs(glm::dot(plane.normal, *l.position) - plane.distance_m);
      ss += d * d;
      plane.max_m = std::max(plane.max_m, d);
    }
    plane.rms_m = std::sqrt(ss / double(cal.lights.size()));
    cal.plane = plane;
  }
  return cal;
}

}  // namespace

Expected<std::vector<fs::path>> list_photographs(const fs::path& folder) {
  std::error_code ec;
  if (!fs::is_directory(folder, ec)) return make_error(folder.string(), "", "is not a folder");
  std::vector<fs::path> files;
  for (const auto& e : fs::directory_iterator(folder, ec))
    if (e.is_regular_file() && is_image_file(e.path())) files.push_back(e.path());
  if (ec) return make_error(folder.string(), "", ec.message());
  std::sort(files.begin(), files.end());
  if (files.empty()) return make_error(folder.string(), "", "holds no photographs");
  return files;
}

Expected<Calibration> calibrate(const std::vector<fs::path>& photos, const CalibrateOptions& o) {
  std::vector<std::string> names;
  for (const auto& p : photos) names.push_back(p.filename().string());
  return run(
      photos.size(), names,
      [&](size_t i, PhotoStorage* storage) -> Expected<const Image*> {
        if (Status s = lightfield::read_image_into(photos[i], o.max_pixels, &storage->image,
                                                   &storage->file_bytes);
            !s)
          return s.error();
        return &storage->image;
      },
      [&](size_t i) -> Expected<std::pair<int, int>> {
        auto h = lightfield::read_image_header(photos[i]);
        if (!h) return h.error();
        return std::pair{h->width, h->height};
      },
      o);
}

Expected<Calibration> calibrate_images(const std::vector<Image>& images,
                                       const std::vector<std::string>& names,
                                       const CalibrateOptions& o) {
  if (names.size() != images.size()) return Error{"calibrate: one name per image"};
  return run(
      images.size(), names,
      [&](size_t i, PhotoStorage*) -> Expected<const Image*> { return &images[i]; },
      [&](size_t i) -> Expected<std::pair<int, int>> {
        return std::pair{images[i].width, images[i].height};
      },
      o);
}

Status write_calibration(const fs::path& file, const Calibration& cal) {
  std::string ext = file.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
  if (ext == ".lp") {
    std::vector<interop::LpEntry> entries;
    for (const auto& l : cal.lights)
      entries.push_back({l.file, interop::rig_to_rti(l.direction), 0});
    return interop::write_lp(file, entries);
  }
  if (ext != ".csv")
    return make_error(file.string(), "", "must end in .lp (directions) or .csv (positions)");
  if (!cal.positions())
    return make_error(file.string(), "",
                      "positions need two spheres or more, --sphere-radius and --camera (write "
                      "directions to a .lp)");
  std::string text = "file,x,y,z\n";
  char row[256];
  for (const auto& l : cal.lights) {
    std::snprintf(row, sizeof row, ",%.9g,%.9g,%.9g\n", l.position->x, l.position->y,
                  l.position->z);
    text += l.file + row;
  }
  return lightfield::write_file_atomic(file, text);
}

Status draw_calibration(const fs::path& png, const Calibration& cal) {
  const Image& m = cal.mean;
  if (m.empty()) return make_error(png.string(), "", "no mean image to draw on");
  std::vector<float> y(size_t(m.width) * m.height);
  for (size_t p = 0; p < y.size(); ++p) y[p] = luminance(&m.pixels[p * 3], 3);
  std::vector<float> sorted = y;
  std::nth_element(sorted.begin(), sorted.begin() + sorted.size() * 99 / 100, sorted.end());
  const float top = std::max(sorted[sorted.size() * 99 / 100], 1e-6f);
  cv::Mat img(m.height, m.width, CV_8UC3);
  for (int j = 0; j < m.height; ++j)
    for (int i = 0; i < m.width; ++i) {
      const float* px = &m.pixels[(size_t(j) * m.width + i) * 3];
      for (int k = 0; k < 3; ++k) {
        const float v = std::clamp(px[k] / top, 0.0f, 1.0f);
        img.at<cv::Vec3b>(j, i)[k] = uint8_t(255.0f * std::pow(v, 1 / 2.2f) + 0.5f);
      }
    }
  const int shift = 4;  // sub-pixel drawing: coordinates in 1/16 pixel
  auto fixed = [&](glm::dvec2 p) {
    return cv::Point(int(std::lround((p.x - 0.5) * (1 << shift))),
                     int(std::lround((p.y - 0.5) * (1 << shift))));
  };
  for (size_t k = 0; k < cal.spheres.size(); ++k) {
    const SphereOutline& o = cal.spheres[k].outline;
    cv::circle(img, fixed(o.center), int(std::lround(o.radius * (1 << shift))),
               cv::Scalar(40, 220, 40), 1, cv::LINE_AA, shift);
    cv::putText(img, "sphere " + std::to_string(k + 1),
                cv::Point(int(o.center.x - o.radius), int(o.center.y - o.radius - 4)),
                cv::FONT_HERSHEY_SIMPLEX, 0.4, cv::Scalar(40, 220, 40), 1, cv::LINE_AA);
  }
  for (size_t i = 0; i < cal.lights.size(); ++i)
    for (const auto& h : cal.lights[i].highlights) {
      if (!h) continue;
      const cv::Point c = fixed(*h);
      const int arm = 3 << shift;
      cv::line(img, c - cv::Point(arm, 0), c + cv::Point(arm, 0), cv::Scalar(255, 60, 60), 1,
               cv::LINE_AA, shift);
      cv::line(img, c - cv::Point(0, arm), c + cv::Point(0, arm), cv::Scalar(255, 60, 60), 1,
               cv::LINE_AA, shift);
      cv::putText(img, std::to_string(i + 1), cv::Point(int(h->x) + 3, int(h->y) - 3),
                  cv::FONT_HERSHEY_PLAIN, 0.6, cv::Scalar(255, 255, 0), 1, cv::LINE_AA);
    }
  std::vector<uint8_t> data(img.data, img.data + size_t(m.width) * m.height * 3);
  return lightfield::write_png8(png, m.width, m.height, 3, data);
}

std::string calibration_json(const Calibration& cal) {
  auto vec = [](const glm::dvec3& v) { return nlohmann::json::array({v.x, v.y, v.z}); };
  nlohmann::json j;
  j["width"] = cal.width;
  j["height"] = cal.height;
  nlohmann::json spheres = nlohmann::json::array();
  for (const auto& s : cal.spheres) {
    nlohmann::json e = {{"center_px", {s.outline.center.x, s.outline.center.y}},
                        {"radius_px", s.outline.radius},
                        {"edge_rms_px", s.edge_rms_px},
                        {"edge_points", s.edge_points}};
    if (s.center_rig) e["center_m"] = vec(*s.center_rig);
    spheres.push_back(e);
  }
  j["spheres"] = spheres;
  nlohmann::json lights = nlohmann::json::array();
  for (const auto& l : cal.lights) {
    nlohmann::json e = {{"file", l.file},
                        {"direction", vec(l.direction)},
                        {"direction_spread_deg", l.direction_spread_deg}};
    if (l.position) {
      e["position"] = vec(*l.position);
      e["residual_m"] = l.residual_m;
    }
    nlohmann::json hs = nlohmann::json::array();
    for (const auto& h : l.highlights)
      hs.push_back(h ? nlohmann::json::array({h->x, h->y}) : nlohmann::json(nullptr));
    e["highlights_px"] = hs;
    lights.push_back(e);
  }
  j["lights"] = lights;
  nlohmann::json rejected = nlohmann::json::array();
  for (const auto& r : cal.rejected) rejected.push_back({{"file", r.file}, {"reason", r.reason}});
  j["rejected"] = rejected;
  if (cal.plane)
    j["plane"] = {{"normal", vec(cal.plane->normal)},
                  {"distance_m", cal.plane->distance_m},
                  {"rms_m", cal.plane->rms_m},
                  {"max_m", cal.plane->max_m}};
  return j.dump(2);
}

}  // namespace vlight::capture
