#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <opencv2/imgproc.hpp>

#include "frame_producer.h"
#include "knn.h"

namespace vlight::lightfield::methods {
namespace {

// Barycentric weights in the containing triangle of the Delaunay triangulation (OpenCV
// Subdiv2D) of the samples' 2-D layout. Point location uses a uniform grid of triangle buckets,
// so weights() is const and thread-safe. Degenerate layouts (fewer than 3 distinct points,
// all collinear) fall back to knn:3.
class DelaunayInterpolant final : public Interpolant {
 public:
  explicit DelaunayInterpolant(const LightGrid& grid) : grid_(grid), fallback_(grid, 3) {
    triangulate();
  }
  std::string name() const override { return "delaunay"; }
  const std::vector<std::array<int, 3>>& triangles() const { return triangles_; }

  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    if (triangles_.empty()) {
      fallback_.compute(q.index_point, out);
      out->fell_back = true;
      return;
    }
    const glm::dvec2 p = q.layout_point;
    int best = -1;
    double best_min = -INFINITY, best_b[3] = {0, 0, 0};
    auto test = [&](int t) {
      double b[3];
      barycentric(t, p, b);
      double mn = std::min({b[0], b[1], b[2]});
      if (mn > best_min) {
        best_min = mn, best = t;
        std::copy(b, b + 3, best_b);
      }
    };
    int cx = std::clamp(int((p.x - min_.x) / cell_.x), 0, grid_n_ - 1);
    int cy = std::clamp(int((p.y - min_.y) / cell_.y), 0, grid_n_ - 1);
    for (int t : buckets_[cy * grid_n_ + cx]) test(t);
    if (best_min < -1e-9)  // not inside any bucketed triangle (outside the hull): search all
      for (int t = 0; t < int(triangles_.size()); ++t) test(t);
    for (int i = 0; i < 3; ++i) out->add(triangles_[best][i], std::max(best_b[i], 0.0));
    out->normalize();
    merge_duplicates(out);
  }

 private:
  void barycentric(int t, const glm::dvec2& p, double* b) const {
    const auto& tri = triangles_[t];
    const glm::dvec2 a = grid_.layout_coord(tri[0]), bb = grid_.layout_coord(tri[1]),
                     c = grid_.layout_coord(tri[2]);
    const double det = (bb.y - c.y) * (a.x - c.x) + (c.x - bb.x) * (a.y - c.y);
    b[0] = ((bb.y - c.y) * (p.x - c.x) + (c.x - bb.x) * (p.y - c.y)) / det;
    b[1] = ((c.y - a.y) * (p.x - c.x) + (a.x - c.x) * (p.y - c.y)) / det;
    b[2] = 1.0 - b[0] - b[1];
  }

  // Exactness at a vertex: a weight of (numerically) 1 becomes exactly 1.
  static void merge_duplicates(Weights* w) {
    for (int i = 0; i < w->count; ++i)
      if (w->items[i].weight > 1.0 - 1e-12) {
        int s = w->items[i].sample;
        w->clear();
        w->add(s, 1.0);
        return;
      }
  }

  void triangulate() {
    const int n = grid_.size();
    glm::dvec2 lo(INFINITY), hi(-INFINITY);
    for (int i = 0; i < n; ++i) {
      lo = glm::min(lo, grid_.layout_coord(i));
      hi = glm::max(hi, grid_.layout_coord(i));
    }
    const glm::dvec2 ext = glm::max(hi - lo, glm::dvec2(1e-6));
    if (n < 3) return;
    // Subdiv2D works in float; triangulate in coordinates normalised to [0, 1] for precision.
    cv::Subdiv2D subdiv(cv::Rect(-1, -1, 3, 3));
    std::map<std::pair<float, float>, int> point_to_sample;  // duplicates: the first sample
    for (int i = 0; i < n; ++i) {
      glm::dvec2 u = (grid_.layout_coord(i) - lo) / ext;
      cv::Point2f pt(float(u.x), float(u.y));
      if (point_to_sample.emplace(std::pair{pt.x, pt.y}, i).second) subdiv.insert(pt);
    }
    std::vector<cv::Vec6f> tris;
    subdiv.getTriangleList(tris);
    for (const auto& t : tris) {
      std::array<int, 3> s;
      bool real = true;  // triangles touching Subdiv2D's virtual outer vertices are dropped
      for (int k = 0; k < 3 && real; ++k) {
        auto it = point_to_sample.find({t[2 * k], t[2 * k + 1]});
        if (it == point_to_sample.end())
          real = false;
        else
          s[k] = it->second;
      }
      if (!real) continue;
      const glm::dvec2 a = grid_.layout_coord(s[0]), b = grid_.layout_coord(s[1]),
                       c = grid_.layout_coord(s[2]);
      double area = 0.5 * std::abs((b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x));
      if (area < 1e-14 * ext.x * ext.y) continue;
      triangles_.push_back(s);
    }
    if (triangles_.empty()) return;
    grid_n_ = std::clamp(int(std::sqrt(double(triangles_.size()))), 1, 256);
    min_ = lo;
    cell_ = ext / double(grid_n_);
    buckets_.assign(size_t(grid_n_) * grid_n_, {});
    for (int t = 0; t < int(triangles_.size()); ++t) {
      glm::dvec2 tlo(INFINITY), thi(-INFINITY);
      for (int k = 0; k < 3; ++k) {
        tlo = glm::min(tlo, grid_.layout_coord(triangles_[t][k]));
        thi = glm::max(thi, grid_.layout_coord(triangles_[t][k]));
      }
      int x0 = std::clamp(int((tlo.x - min_.x) / cell_.x), 0, grid_n_ - 1);
      int x1 = std::clamp(int((thi.x - min_.x) / cell_.x), 0, grid_n_ - 1);
      int y0 = std::clamp(int((tlo.y - min_.y) / cell_.y), 0, grid_n_ - 1);
      int y1 = std::clamp(int((thi.y - min_.y) / cell_.y), 0, grid_n_ - 1);
      for (int y = y0; y <= y1; ++y)
        for (int x = x0; x <= x1; ++x) buckets_[size_t(y) * grid_n_ + x].push_back(t);
    }
  }

  const LightGrid& grid_;
  KnnInterpolant fallback_;
  std::vector<std::array<int, 3>> triangles_;  // sample indices
  std::vector<std::vector<int>> buckets_;
  int grid_n_ = 1;
  glm::dvec2 min_{0.0}, cell_{1.0};
};

std::unique_ptr<Interpolant> make(const LightGrid& grid, int) {
  return std::make_unique<DelaunayInterpolant>(grid);
}

}  // namespace

std::vector<std::array<int, 3>> delaunay_triangles(const LightGrid& grid) {
  return DelaunayInterpolant(grid).triangles();
}

extern constinit const MethodEntry kDelaunay{
    .name = "delaunay",
    .description = "barycentric weights of the three images whose lights enclose the query (C0)",
    .traits = {.exact_at_samples = true, .continuous = true},
    .make = make_weighted<make>,
    .make_interpolant = make,
};

}  // namespace vlight::lightfield::methods
