#include "vlight/lightfield/interpolants.h"

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <map>

namespace vlight::lightfield {

std::string MethodSpec::name() const {
  switch (kind) {
    case Kind::kNearest: return "nearest";
    case Kind::kKnn: return "knn:" + std::to_string(k);
    case Kind::kDelaunay: return "delaunay";
    case Kind::kPtm:
    case Kind::kHsh: return model().name();
    case Kind::kNearfield: return "nearfield";
    case Kind::kRbf: return "rbf";
  }
  return "?";
}

ModelSpec MethodSpec::model() const {
  ModelSpec s;
  s.basis = kind == Kind::kPtm ? ModelSpec::Basis::kPtm : ModelSpec::Basis::kHsh;
  s.order = order;
  return s;
}

Expected<MethodSpec> parse_method(const std::string& text) {
  MethodSpec m;
  if (text == "nearest") {
    m.kind = MethodSpec::Kind::kNearest;
    m.k = 1;
    return m;
  }
  if (text == "delaunay") {
    m.kind = MethodSpec::Kind::kDelaunay;
    return m;
  }
  if (text == "rbf") {
    m.kind = MethodSpec::Kind::kRbf;
    return m;
  }
  if (text == "nearfield") {
    m.kind = MethodSpec::Kind::kNearfield;
    return m;
  }
  if (text == "knn") return m;
  if (text == "ptm" || text.rfind("hsh", 0) == 0) {
    auto spec = parse_model_spec(text);
    if (!spec) return spec.error();
    m.kind = spec->basis == ModelSpec::Basis::kPtm ? MethodSpec::Kind::kPtm : MethodSpec::Kind::kHsh;
    m.order = spec->order;
    return m;
  }
  if (text.rfind("knn:", 0) == 0) {
    const std::string num = text.substr(4);
    char* end = nullptr;
    long k = std::strtol(num.c_str(), &end, 10);
    if (num.empty() || *end != '\0' || k < 1 || k > kMaxK)
      return Error{"method '" + text + "': K must be an integer in 1.." + std::to_string(kMaxK)};
    m.k = int(k);
    return m;
  }
  return Error{"method '" + text + "': unknown (use nearest, knn:K, delaunay, rbf, nearfield, ptm or hsh:N)"};
}

namespace {

constexpr double kExact = 1e-9;  // index-space distance treated as "at the sample"

// Sample index of the lowest-numbered sample at (numerically) zero distance, else -1.
int exact_hit(const int* idx, const double* dist, int n) {
  int best = -1;
  for (int i = 0; i < n && dist[i] <= kExact; ++i)
    if (best < 0 || idx[i] < best) best = idx[i];
  return best;
}

class NearestInterpolant final : public Interpolant {
 public:
  explicit NearestInterpolant(const LightGrid& grid) : grid_(grid) {}
  std::string name() const override { return "nearest"; }
  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    int idx[2];
    double dist[2];
    int n = grid_.knn(q.index_point, 2, idx, dist);
    int hit = exact_hit(idx, dist, n);
    out->add(hit >= 0 ? hit : idx[0], 1.0);
  }

 private:
  const LightGrid& grid_;
};

// Inverse-distance weights over the K nearest samples (the paper's alpha blend), in Franke and
// Nielson's modified-Shepard form: w_i = ((R - d_i) / (R d_i))^2 with R the distance of the
// (K+1)-th nearest sample, so a sample's weight reaches 0 before it leaves the neighbour set and
// the blend stays continuous as the light moves. Exact at samples.
class KnnInterpolant final : public Interpolant {
 public:
  KnnInterpolant(const LightGrid& grid, int k) : grid_(grid), k_(std::clamp(k, 1, kMaxK)) {}
  std::string name() const override { return "knn:" + std::to_string(k_); }
  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    compute(q.index_point, out);
  }
  void compute(const glm::dvec3& p, Weights* out) const {
    int idx[kMaxK + 1];
    double dist[kMaxK + 1];
    int n = grid_.knn(p, k_ + 1, idx, dist);
    int hit = exact_hit(idx, dist, n);
    if (hit >= 0) {
      out->add(hit, 1.0);
      return;
    }
    const bool tapered = n > k_;
    const int m = std::min(n, k_);
    const double R = tapered ? dist[k_] : 0.0;
    for (int i = 0; i < m; ++i) {
      double w = tapered ? (R - dist[i]) / (R * dist[i]) : 1.0 / dist[i];
      out->add(idx[i], w * w);
    }
    out->normalize();
    if (out->count == 0) {  // all neighbours tied with the (K+1)-th: plain inverse distance
      for (int i = 0; i < m; ++i) out->add(idx[i], 1.0 / (dist[i] * dist[i]));
      out->normalize();
    }
  }

 private:
  const LightGrid& grid_;
  int k_;
};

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
        if (it == point_to_sample.end()) real = false;
        else s[k] = it->second;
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

}  // namespace

// Normalised Gaussian weights over the nearest samples, w_i = exp(-d_i^2 / (2 s^2)) / sum, with
// the width s adapted to the local light spacing: kRbfWidth times the spacing of the nearby
// samples (each sample's distance to its nearest neighbour), averaged with inverse-distance
// weights so that s varies smoothly. Smooth in the light's position; not exact at samples.
class RbfInterpolant final : public Interpolant {
 public:
  static constexpr int kNeighbours = 16;
  static constexpr double kRbfWidth = 0.35;
  explicit RbfInterpolant(const LightGrid& grid) : grid_(grid), spacing_(size_t(grid.size()), 1.0) {
    for (int i = 0; i < grid.size(); ++i) {
      int idx[2];
      double dist[2];
      const int n = grid.knn(grid.index_coord(i), 2, idx, dist);
      double d = 0;
      for (int j = 0; j < n; ++j)
        if (idx[j] != i) d = dist[j];
      spacing_[i] = d > 1e-12 ? d : 0.0;  // 0: a single sample, or duplicates only
    }
    double mean = 0;
    int count = 0;
    for (double d : spacing_)
      if (d > 0) mean += d, ++count;
    mean = count ? mean / count : 1.0;
    for (double& d : spacing_)
      if (!(d > 0)) d = mean;  // duplicates take the typical spacing
  }
  std::string name() const override { return "rbf"; }
  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    int idx[kNeighbours];
    double dist[kNeighbours];
    const int n = grid_.knn(q.index_point, kNeighbours, idx, dist);
    double sw = 0, ss = 0;
    for (int i = 0; i < n; ++i) {
      const double w = 1.0 / (dist[i] * dist[i] + 1e-12);
      sw += w;
      ss += w * spacing_[idx[i]];
    }
    const double s = kRbfWidth * ss / sw;
    const double inv = 1.0 / (2 * s * s);
    for (int i = 0; i < n; ++i) {
      const double w = std::exp(-dist[i] * dist[i] * inv);
      if (w > 1e-6) out->add(idx[i], w);
    }
    if (out->count == 0) out->add(idx[0], 1.0);  // far outside: the nearest
    out->normalize();
  }

 private:
  const LightGrid& grid_;
  std::vector<double> spacing_;
};

std::unique_ptr<Interpolant> make_interpolant(const LightGrid& grid, const MethodSpec& spec) {
  switch (spec.kind) {
    case MethodSpec::Kind::kNearest: return std::make_unique<NearestInterpolant>(grid);
    case MethodSpec::Kind::kKnn: return std::make_unique<KnnInterpolant>(grid, spec.k);
    case MethodSpec::Kind::kDelaunay: return std::make_unique<DelaunayInterpolant>(grid);
    case MethodSpec::Kind::kRbf: return std::make_unique<RbfInterpolant>(grid);
    case MethodSpec::Kind::kPtm:
    case MethodSpec::Kind::kHsh:
    case MethodSpec::Kind::kNearfield: return nullptr;
  }
  return nullptr;
}

}  // namespace vlight::lightfield
