#include "vlight/lightfield/light_grid.h"

#include <algorithm>
#include <cmath>
#include <flann/flann.hpp>

namespace vlight::lightfield {

const char* to_string(QueryStatus s) {
  switch (s) {
    case QueryStatus::kOk:
      return "ok";
    case QueryStatus::kExtrapolated:
      return "extrapolated";
    case QueryStatus::kParallel:
      return "parallel";
    case QueryStatus::kPointingAway:
      return "pointing_away";
    case QueryStatus::kBehindObject:
      return "behind_object";
    case QueryStatus::kZeroDirection:
      return "zero_direction";
    case QueryStatus::kInvalidPose:
      return "invalid_pose";
  }
  return "unknown";
}

namespace {

double cross2(const glm::dvec2& o, const glm::dvec2& a, const glm::dvec2& b) {
  return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

// Andrew's monotone chain; counter-clockwise, no collinear points. 1 or 2 points when the
// layout is degenerate.
std::vector<glm::dvec2> convex_hull(std::vector<glm::dvec2> p) {
  std::sort(p.begin(), p.end(),
            [](auto& a, auto& b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
  p.erase(std::unique(p.begin(), p.end()), p.end());
  if (p.size() < 3) return p;
  std::vector<glm::dvec2> h(2 * p.size());
  size_t k = 0;
  for (size_t i = 0; i < p.size(); ++i) {
    while (k >= 2 && cross2(h[k - 2], h[k - 1], p[i]) <= 0) --k;
    h[k++] = p[i];
  }
  for (size_t i = p.size() - 1, t = k + 1; i > 0; --i) {
    while (k >= t && cross2(h[k - 2], h[k - 1], p[i - 1]) <= 0) --k;
    h[k++] = p[i - 1];
  }
  h.resize(k - 1);
  if (h.size() < 3) {  // all collinear: keep the two extremes
    return {p.front(), p.back()};
  }
  return h;
}

glm::dvec2 closest_on_segment(const glm::dvec2& p, const glm::dvec2& a, const glm::dvec2& b) {
  glm::dvec2 ab = b - a;
  double len2 = glm::dot(ab, ab);
  double t = len2 > 0 ? std::clamp(glm::dot(p - a, ab) / len2, 0.0, 1.0) : 0.0;
  return a + t * ab;
}

bool finite3(const glm::dvec3& v) {
  return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

}  // namespace

struct LightGrid::Impl {
  LightDomain domain;
  std::vector<LightSample> samples;
  int dim = 2;
  std::vector<float> coords;  // n x dim, FLANN's data (must outlive the index)
  std::vector<glm::dvec3> index_coords;
  std::vector<glm::dvec2> layout;
  std::vector<glm::dvec2> hull;
  glm::dvec3 pole{0, 0, -1}, e1{1, 0, 0}, e2{0, 1, 0};  // directional layout basis
  std::unique_ptr<flann::Index<flann::L2<float>>> index;

  glm::dvec2 to_layout(const glm::dvec3& p) const {
    if (domain.kind == DomainKind::kPlanar) return {p.x, p.y};
    // Azimuthal equidistant projection around the pole.
    double c = std::clamp(glm::dot(p, pole), -1.0, 1.0);
    double theta = std::acos(c);
    glm::dvec2 t(glm::dot(p, e1), glm::dot(p, e2));
    double len = glm::length(t);
    if (len < 1e-15) return {0, 0};
    return t * (theta / len);
  }

  glm::dvec3 to_index(const glm::dvec2& q) const {
    if (domain.kind == DomainKind::kPlanar) return {q.x, q.y, 0.0};
    double theta = glm::length(q);
    if (theta < 1e-15) return pole;
    glm::dvec2 u = q / theta;
    return glm::normalize(std::cos(theta) * pole + std::sin(theta) * (u.x * e1 + u.y * e2));
  }

  // A point astronomically far away (a nearly parallel line) is first clamped, coordinate by
  // coordinate, to the hull's bounding box widened by a million times its size, so that squared
  // distances stay finite; that moves neither the nearest edge nor the position along it.
  void pull_in(glm::dvec2* p) const {
    glm::dvec2 lo(INFINITY), hi(-INFINITY);
    for (const auto& h : hull) lo = glm::min(lo, h), hi = glm::max(hi, h);
    const glm::dvec2 margin = 1e6 * (hi - lo) + glm::dvec2(1.0);
    *p = glm::clamp(*p, lo - margin, hi + margin);
  }

  // Clamps a layout point into the captured hull; true if it moved.
  bool clamp(glm::dvec2* p) const {
    if (hull.size() == 1) {
      bool moved = glm::length(*p - hull[0]) > 1e-9;
      *p = hull[0];
      return moved;
    }
    if (hull.size() == 2) {
      pull_in(p);
      glm::dvec2 c = closest_on_segment(*p, hull[0], hull[1]);
      bool moved = glm::length(*p - c) > 1e-9;
      *p = c;
      return moved;
    }
    bool inside = true;
    for (size_t i = 0; i < hull.size(); ++i)
      if (cross2(hull[i], hull[(i + 1) % hull.size()], *p) < -1e-12) inside = false;
    if (inside) return false;
    pull_in(p);
    glm::dvec2 best = hull[0];
    double best_d2 = INFINITY;
    for (size_t i = 0; i < hull.size(); ++i) {
      glm::dvec2 q = closest_on_segment(*p, hull[i], hull[(i + 1) % hull.size()]);
      double d2 = glm::dot(q - *p, q - *p);
      if (d2 < best_d2) best_d2 = d2, best = q;
    }
    *p = best;
    return best_d2 > 1e-18;
  }
};

LightGrid::LightGrid(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
LightGrid::LightGrid(LightGrid&&) noexcept = default;
LightGrid& LightGrid::operator=(LightGrid&&) noexcept = default;
LightGrid::~LightGrid() = default;

Expected<LightGrid> LightGrid::build(const LightDomain& domain, std::vector<LightSample> samples) {
  if (samples.empty()) return Error{"light grid: no lights"};
  if (samples.size() > size_t(kMaxLights))
    return Error{"light grid: more than " + std::to_string(kMaxLights) + " lights"};
  auto im = std::make_unique<Impl>();
  im->domain = domain;
  const bool planar = domain.kind == DomainKind::kPlanar;
  im->dim = planar ? 2 : 3;
  const size_t n = samples.size();
  im->index_coords.resize(n);
  for (size_t i = 0; i < n; ++i) {
    const LightSample& s = samples[i];
    glm::dvec3 c;
    if (planar) {
      if (!finite3(s.position) ||
          glm::any(glm::greaterThan(glm::abs(s.position), glm::dvec3(kMaxCoordinateM))))
        return Error{"light grid: lights[" + std::to_string(i) +
                     "].position is not finite or beyond " + std::to_string(int(kMaxCoordinateM)) +
                     " m"};
      glm::dvec3 rel = s.position - domain.origin;
      c = {glm::dot(rel, domain.u_axis), glm::dot(rel, domain.v_axis), 0.0};
    } else {
      double len = glm::length(s.direction);
      if (!finite3(s.direction) || !(len > 0))
        return Error{"light grid: lights[" + std::to_string(i) +
                     "].direction is not a unit vector"};
      c = s.direction / len;
    }
    im->index_coords[i] = c;
  }
  if (!planar) {
    glm::dvec3 mean(0.0);
    for (auto& c : im->index_coords) mean += c;
    im->pole = glm::length(mean) > 1e-9 ? glm::normalize(mean) : glm::dvec3(0, 0, -1);
    glm::dvec3 a = std::abs(im->pole.x) < 0.9 ? glm::dvec3(1, 0, 0) : glm::dvec3(0, 1, 0);
    im->e1 = glm::normalize(glm::cross(a, im->pole));
    im->e2 = glm::cross(im->pole, im->e1);
  }
  im->layout.resize(n);
  im->coords.resize(n * im->dim);
  for (size_t i = 0; i < n; ++i) {
    im->layout[i] = im->to_layout(im->index_coords[i]);
    for (int d = 0; d < im->dim; ++d) im->coords[i * im->dim + d] = float(im->index_coords[i][d]);
  }
  im->hull = convex_hull(im->layout);
  flann::Matrix<float> data(im->coords.data(), n, size_t(im->dim));
  im->index = std::make_unique<flann::Index<flann::L2<float>>>(
      data, flann::KDTreeSingleIndexParams(/*leaf_max_size=*/8));
  im->index->buildIndex();
  im->samples = std::move(samples);
  return LightGrid(std::move(im));
}

int LightGrid::size() const { return int(impl_->samples.size()); }
int LightGrid::dimension() const { return impl_->dim; }
const LightDomain& LightGrid::domain() const { return impl_->domain; }
const LightSample& LightGrid::sample(int i) const { return impl_->samples[i]; }
glm::dvec3 LightGrid::index_coord(int i) const { return impl_->index_coords[i]; }
glm::dvec2 LightGrid::layout_coord(int i) const { return impl_->layout[i]; }
const std::vector<glm::dvec2>& LightGrid::hull() const { return impl_->hull; }
glm::dvec2 LightGrid::index_to_layout(const glm::dvec3& p) const { return impl_->to_layout(p); }
glm::dvec3 LightGrid::layout_to_index(const glm::dvec2& p) const { return impl_->to_index(p); }

int LightGrid::knn(const glm::dvec3& p, int k, int* indices, double* distances) const {
  k = std::clamp(k, 0, size());
  if (k == 0) return 0;
  float q[3] = {float(p.x), float(p.y), float(p.z)};
  size_t idx[kMaxK + 1];
  float dist[kMaxK + 1];
  k = std::min(k, kMaxK + 1);
  flann::Matrix<float> query(q, 1, size_t(impl_->dim));
  flann::Matrix<size_t> mi(idx, 1, size_t(k));
  flann::Matrix<float> md(dist, 1, size_t(k));
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, /*eps=*/0.0f, /*sorted=*/true);
  // FLANN may find fewer than k (float distances overflowing to inf): use what it returns.
  k = std::min(k, int(impl_->index->knnSearch(query, mi, md, size_t(k), params)));
  for (int i = 0; i < k; ++i) {
    indices[i] = int(idx[i]);
    // Recompute in double from the sample's coordinates (exactness at samples).
    distances[i] = glm::length(impl_->index_coords[idx[i]] - p);
  }
  // Re-sort by the double distances; ties broken by sample index for determinism.
  for (int i = 1; i < k; ++i)
    for (int j = i; j > 0 && (distances[j] < distances[j - 1] ||
                              (distances[j] == distances[j - 1] && indices[j] < indices[j - 1]));
         --j) {
      std::swap(distances[j], distances[j - 1]);
      std::swap(indices[j], indices[j - 1]);
    }
  return k;
}

std::vector<std::pair<int, double>> LightGrid::radius_search(const glm::dvec3& p,
                                                             double radius) const {
  std::vector<std::pair<int, double>> out;
  if (!(radius >= 0) || !finite3(p)) return out;
  float q[3] = {float(p.x), float(p.y), float(p.z)};
  flann::Matrix<float> query(q, 1, size_t(impl_->dim));
  std::vector<std::vector<size_t>> idx;
  std::vector<std::vector<float>> dist;
  flann::SearchParams params(flann::FLANN_CHECKS_UNLIMITED, 0.0f, true);
  impl_->index->radiusSearch(query, idx, dist, float(radius * radius), params);
  for (size_t i : idx[0]) {
    double d = glm::length(impl_->index_coords[i] - p);
    if (d <= radius) out.emplace_back(int(i), d);
  }
  std::sort(out.begin(), out.end(), [](auto& a, auto& b) {
    return a.second < b.second || (a.second == b.second && a.first < b.first);
  });
  return out;
}

LightQuery LightGrid::query(const VirtualLight& light) const {
  const Impl& im = *impl_;
  const LightDomain& d = im.domain;
  LightQuery q;
  const glm::dvec3 P = light.position, D = light.direction;
  const bool cone = light.cone_half_angle_deg.has_value();
  auto unlit = [&](QueryStatus s) {
    q.status = s;
    q.lit = false;
    q.layout_point = im.hull.empty() ? glm::dvec2(0) : im.hull[0];
    q.index_point = im.to_index(q.layout_point);
    return q;
  };
  if (!finite3(P) || !finite3(D) || !std::isfinite(light.falloff) ||
      !std::isfinite(light.intensity.x) || !std::isfinite(light.intensity.y) ||
      !std::isfinite(light.intensity.z) ||
      (cone && !(*light.cone_half_angle_deg > 0 && *light.cone_half_angle_deg < 180)))
    return unlit(QueryStatus::kInvalidPose);
  const double dlen = glm::length(D);
  if (!(dlen > 1e-12)) return unlit(QueryStatus::kZeroDirection);
  const glm::dvec3 dir = D / dlen;
  const glm::dvec3 to_object = d.object_center - P;
  if (cone && glm::dot(dir, to_object) <= 0) return unlit(QueryStatus::kPointingAway);

  glm::dvec2 layout;
  if (d.kind == DomainKind::kPlanar) {
    const glm::dvec3 n = d.normal;
    // Past the proxy plane through the object centre: the object is lit from behind.
    if (glm::dot(n, P - d.object_center) > 0) return unlit(QueryStatus::kBehindObject);
    const double nd = glm::dot(n, dir);
    glm::dvec3 Q;
    if (std::abs(nd) < 1e-9) {
      q.status = QueryStatus::kParallel;
      Q = P - glm::dot(n, P - d.origin) * n;  // P's orthogonal projection onto the plane
    } else {
      // The line (not the ray) through P along D meets the plane (paper Sect. 5.3).
      const double s = glm::dot(n, d.origin - P) / nd;
      Q = P + s * dir;
    }
    q.plane_point = Q;
    glm::dvec3 rel = Q - d.origin;
    layout = {glm::dot(rel, d.u_axis), glm::dot(rel, d.v_axis)};
    if (!std::isfinite(layout.x) || !std::isfinite(layout.y)) {  // |s| overflowed
      q.status = QueryStatus::kParallel;
      rel = P - d.origin;
      layout = {glm::dot(rel, d.u_axis), glm::dot(rel, d.v_axis)};
    }
  } else {
    // Directional: the light's direction as seen from the object centre.
    glm::dvec3 L = P - d.object_center;
    double len = glm::length(L);
    if (!(len > 1e-12)) return unlit(QueryStatus::kInvalidPose);
    L /= len;
    if (glm::dot(L, im.pole) < 0) return unlit(QueryStatus::kBehindObject);
    layout = im.to_layout(L);
    q.plane_point = d.object_center + L;
  }
  if (im.clamp(&layout) && q.status == QueryStatus::kOk) q.status = QueryStatus::kExtrapolated;
  q.layout_point = layout;
  q.index_point = im.to_index(layout);
  return q;
}

}  // namespace vlight::lightfield
