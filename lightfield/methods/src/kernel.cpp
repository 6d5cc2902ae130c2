// kernel: exact kernel interpolation over every captured light. With unit light directions d
// (a planar package's: from the object centre to each light) and a Gaussian kernel
// phi(r) = exp(-r^2 / (2 s^2)) of their chord distance, the interpolant with a constant trend
//   s(Q) = sum_j c_j phi(|Q - d_j|) + c0,   [Phi + lambda I, 1; 1^T, 0] [c; c0] = [f; 0]
// gives weights w(Q) = C phi(Q) + b, where [C, b; b^T, .] is that matrix's inverse: they sum to
// 1 and reproduce a captured image at its light when lambda = 0. Solved once at start-up; a
// frame is one weighted blend of all N images, weights signed.
//
// The width s and lambda are chosen per dataset by leave-one-out in closed form (Rippa 1999; for
// the augmented system, Fasshauer and Zhang 2007): the error at light i when it is left out is
// c_i / C_ii, so the squared error summed over the images' pixels is
//   E(s, lambda) = sum_i (C G C)_ii / C_ii^2,   G = F F^T,
// with F the images (normalised by their capture intensity and exposure) and G computed once.
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <vector>

#include "frame_producer.h"

namespace vlight::lightfield::methods {
namespace {

constexpr double kSameDirection = 1e-9;  // chord distance: duplicates of one light

// The lights' unit directions, duplicates merged: unique[k] is a direction, group[i] the
// unique direction of sample i, first[k] the lowest-numbered sample at direction k (which takes
// its weight, as knn's exact hit does).
struct Directions {
  std::vector<glm::dvec3> unique;
  std::vector<int> group;
  std::vector<int> group_size;
  std::vector<int> first;
};

// The unit direction of an index-space point: itself (directional), or from the object centre
// to its point on the light plane (planar; the query's point is hull-clamped, as every method's).
glm::dvec3 index_direction(const LightDomain& d, const glm::dvec3& index_point) {
  if (d.kind == DomainKind::kDirectional) return index_point;
  const glm::dvec3 v =
      d.origin + index_point.x * d.u_axis + index_point.y * d.v_axis - d.object_center;
  const double len = glm::length(v);
  return len > 0 && std::isfinite(len) ? v / len : glm::dvec3(0, 0, -1);
}

Directions directions(const LightGrid& grid) {
  Directions out;
  for (int i = 0; i < grid.size(); ++i) {
    const glm::dvec3 d = index_direction(grid.domain(), grid.index_coord(i));
    int g = -1;
    for (size_t k = 0; k < out.unique.size() && g < 0; ++k)
      if (glm::length(out.unique[k] - d) <= kSameDirection) g = int(k);
    if (g < 0) {
      g = int(out.unique.size());
      out.unique.push_back(d);
      out.group_size.push_back(0);
      out.first.push_back(i);
    }
    out.group.push_back(g);
    ++out.group_size[size_t(g)];
  }
  return out;
}

// The inverse of the augmented matrix for width s and ridge lambda, or empty when singular or
// ill-conditioned.
cv::Mat augmented_inverse(const std::vector<glm::dvec3>& d, double s, double lambda) {
  const int n = int(d.size());
  cv::Mat B(n + 1, n + 1, CV_64F, cv::Scalar(0));
  const double inv = 1.0 / (2 * s * s);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const glm::dvec3 r = d[size_t(i)] - d[size_t(j)];
      B.at<double>(i, j) = std::exp(-glm::dot(r, r) * inv) + (i == j ? lambda : 0.0);
    }
    B.at<double>(i, n) = B.at<double>(n, i) = 1.0;
  }
  cv::Mat Binv;
  if (cv::invert(B, Binv, cv::DECOMP_LU) == 0) return {};
  // Refused when ill-conditioned (its 1-norm condition number beyond 1e10): the weights and the
  // leave-one-out error would be rounding noise.
  auto norm1 = [](const cv::Mat& A) {
    double best = 0;
    for (int j = 0; j < A.cols; ++j) {
      double col = 0;
      for (int i = 0; i < A.rows; ++i) col += std::abs(A.at<double>(i, j));
      best = std::max(best, col);
    }
    return best;
  };
  const double cond = norm1(B) * norm1(Binv);
  if (!(cond < 1e10)) return {};
  return Binv;
}

// Rippa's leave-one-out error for the inverse `Binv` and the Gram matrix `G` (unique lights).
double loo_error(const cv::Mat& Binv, const cv::Mat& G) {
  const int n = G.rows;
  const cv::Mat C = Binv(cv::Rect(0, 0, n, n));
  const cv::Mat CG = C * G;
  double e = 0;
  for (int i = 0; i < n; ++i) {
    const double cii = C.at<double>(i, i);
    if (!(std::abs(cii) > 1e-300)) return HUGE_VAL;
    double ci = 0;  // (C G C)_ii
    for (int k = 0; k < n; ++k) ci += CG.at<double>(i, k) * C.at<double>(k, i);
    e += ci / (cii * cii);
  }
  return std::isfinite(e) && e >= 0 ? e : HUGE_VAL;
}

// The median distance from each unique light to its nearest other: the kernel width's scale.
double typical_spacing(const std::vector<glm::dvec3>& d) {
  std::vector<double> nn;
  for (size_t i = 0; i < d.size(); ++i) {
    double best = HUGE_VAL;
    for (size_t j = 0; j < d.size(); ++j)
      if (i != j) best = std::min(best, glm::length(d[i] - d[j]));
    if (std::isfinite(best)) nn.push_back(best);
  }
  if (nn.empty()) return 0.5;
  std::nth_element(nn.begin(), nn.begin() + nn.size() / 2, nn.end());
  return std::max(nn[nn.size() / 2], 1e-6);
}

class KernelInterpolant final : public Interpolant {
 public:
  // At most kMaxWeights lights (fit_kernel and make_interpolant see to it). A singular or
  // ill-conditioned system leaves only the trend: equal weights.
  KernelInterpolant(const LightGrid& grid, Directions dirs, double width, double lambda)
      : grid_(grid), dirs_(std::move(dirs)), width_(width), lambda_(lambda) {
    const int n = int(dirs_.unique.size());
    const cv::Mat Binv = augmented_inverse(dirs_.unique, width_, lambda_);
    C_.assign(size_t(n) * n, 0.0);
    b_.assign(size_t(n), 0.0);
    if (Binv.empty()) {  // only the mean of the lights is left: equal weights
      for (int i = 0; i < n; ++i) b_[size_t(i)] = 1.0 / n;
      return;
    }
    for (int i = 0; i < n; ++i) {
      for (int j = 0; j < n; ++j) C_[size_t(i) * n + j] = Binv.at<double>(i, j);
      b_[size_t(i)] = Binv.at<double>(i, n);
    }
  }
  std::string name() const override { return "kernel"; }
  MethodTuning tuning() const override { return {width_, lambda_}; }
  // w_g(Q) = sum_j C[g][j] phi_j(Q) + b[g] over the unique directions g (no exact-hit snap).
  const Directions& directions() const { return dirs_; }
  const std::vector<double>& C() const { return C_; }
  const std::vector<double>& b() const { return b_; }

  // E_Q[w(Q) w(Q)^T] over the grid's samples (N x N, row-major; a direction's weight on its
  // first sample), Q uniform over the lights' hull in layout space (where every query lands,
  // clamped): a lattice over the hull's bounding box fine enough that about kQueryMoment of
  // its points fall inside; directional layouts (azimuthal equidistant, radius = angle from
  // the pole) weighed by sin(rho) / rho, uniform on the sphere. What kernel:K's planes are
  // chosen to keep (light_space_model).
  std::vector<double> query_moment() const {
    constexpr int kQueryMoment = 4096, kMaxSide = 256;
    const int n = int(dirs_.unique.size()), N = grid_.size();
    std::vector<double> M(size_t(N) * N, 0.0);
    if (n == 0) return M;
    std::vector<glm::dvec3> queries;
    std::vector<double> area;  // each query's share of the domain
    const bool directional = grid_.domain().kind == DomainKind::kDirectional;
    const std::vector<glm::dvec2>& hull = grid_.hull();
    if (hull.size() >= 3) {
      glm::dvec2 lo(HUGE_VAL), hi(-HUGE_VAL);
      double hull_area = 0;  // the shoelace formula
      for (size_t e = 0; e < hull.size(); ++e) {
        const glm::dvec2 a = hull[e], b = hull[(e + 1) % hull.size()];
        lo = glm::min(lo, a), hi = glm::max(hi, a);
        hull_area += 0.5 * (a.x * b.y - b.x * a.y);
      }
      const double box = (hi.x - lo.x) * (hi.y - lo.y);
      const double fill = hull_area > 0 && box > 0 ? std::min(1.0, hull_area / box) : 1.0;
      const int side = std::clamp(int(std::ceil(std::sqrt(kQueryMoment / fill))), 64, kMaxSide);
      for (int y = 0; y < side; ++y)
        for (int x = 0; x < side; ++x) {
          const glm::dvec2 l = lo + (hi - lo) * glm::dvec2((x + 0.5) / side, (y + 0.5) / side);
          bool inside = true;  // counter-clockwise hull: left of every edge
          for (size_t e = 0; e < hull.size() && inside; ++e) {
            const glm::dvec2 a = hull[e], b = hull[(e + 1) % hull.size()];
            inside = (b.x - a.x) * (l.y - a.y) - (b.y - a.y) * (l.x - a.x) >= 0;
          }
          if (!inside) continue;
          const double rho = glm::length(l);
          queries.push_back(grid_.layout_to_index(l));
          area.push_back(directional && rho > 1e-9 ? std::sin(rho) / rho : 1.0);
        }
    }
    if (queries.size() < 16) {  // collinear lights or one: the lights themselves
      queries.clear(), area.clear();
      for (int g = 0; g < n; ++g) {
        queries.push_back(grid_.index_coord(dirs_.first[size_t(g)]));
        area.push_back(1.0);
      }
    }
    // W's rows: sqrt(a_q) w(Q_q); then M = W^T W / sum a.
    const double inv = 1.0 / (2 * width_ * width_);
    cv::Mat W(int(queries.size()), n, CV_64F);
    double total = 0;
    tbb::parallel_for(0, int(queries.size()), [&](int q) {
      const glm::dvec3 Q = index_direction(grid_.domain(), queries[size_t(q)]);
      const double a = std::isfinite(area[size_t(q)]) && area[size_t(q)] > 0 ? area[size_t(q)] : 0;
      double phi[kMaxWeights];
      for (int j = 0; j < n; ++j) {
        const glm::dvec3 d = Q - dirs_.unique[size_t(j)];
        phi[j] = std::exp(-glm::dot(d, d) * inv);
      }
      double* row = W.ptr<double>(q);
      for (int i = 0; i < n; ++i) {
        double v = b_[size_t(i)];
        for (int j = 0; j < n; ++j) v += C_[size_t(i) * n + j] * phi[j];
        row[i] = std::isfinite(v) ? std::sqrt(a) * v : 0.0;
      }
    });
    for (double a : area) total += std::isfinite(a) && a > 0 ? a : 0.0;
    cv::Mat Mu;
    cv::mulTransposed(W, Mu, /*aTa=*/true);
    for (int a = 0; a < n; ++a)
      for (int b = 0; b < n; ++b) {
        const double v = total > 0 ? Mu.at<double>(a, b) / total : 0.0;
        M[size_t(dirs_.first[size_t(a)]) * N + dirs_.first[size_t(b)]] = std::isfinite(v) ? v : 0.0;
      }
    return M;
  }

  void weights(const LightQuery& q, Weights* out) const override {
    out->clear();
    if (!q.lit) return;
    const int n = int(dirs_.unique.size());
    double phi[kMaxWeights], wt[kMaxWeights];  // on the stack: weights() is thread-safe
    const glm::dvec3 Q = index_direction(grid_.domain(), q.index_point);
    const double inv = 1.0 / (2 * width_ * width_);
    int exact = -1;
    for (int j = 0; j < n; ++j) {
      const glm::dvec3 r = Q - dirs_.unique[size_t(j)];
      const double r2 = glm::dot(r, r);
      if (r2 <= kSameDirection * kSameDirection && lambda_ <= 1e-9) exact = j;  // lambda ~ 0
      phi[j] = std::exp(-r2 * inv);
    }
    double sum = 0;
    for (int i = 0; i < n; ++i) {
      double w = b_[size_t(i)];
      const double* row = &C_[size_t(i) * n];
      for (int j = 0; j < n; ++j) w += row[j] * phi[j];
      wt[i] = exact >= 0 ? (i == exact ? 1.0 : 0.0) : (std::isfinite(w) ? w : 0.0);
      sum += wt[i];
    }
    // The weights sum to 1 in exact arithmetic (1^T C = 0, 1^T b = 1); the rounding is spread.
    for (int i = 0; i < n && exact < 0; ++i) wt[i] += (1.0 - sum) / n;
    // A direction's weight goes to its first light (duplicates are the same light).
    for (int g = 0; g < n; ++g)
      if (wt[g] != 0.0) out->add(dirs_.first[size_t(g)], wt[g]);
  }

 private:
  const LightGrid& grid_;
  Directions dirs_;
  double width_, lambda_;
  std::vector<double> C_, b_;
};

// The Gram matrix of the unique directions from the samples' (duplicates averaged).
cv::Mat unique_gram(const std::vector<double>& samples, const Directions& dirs) {
  const int n = int(dirs.unique.size()), N = int(dirs.group.size());
  cv::Mat G(n, n, CV_64F, cv::Scalar(0));
  for (int i = 0; i < N; ++i)
    for (int j = 0; j < N; ++j) {
      const int a = dirs.group[size_t(i)], b = dirs.group[size_t(j)];
      G.at<double>(a, b) += samples[size_t(i) * N + j] /
                            (double(dirs.group_size[size_t(a)]) * dirs.group_size[size_t(b)]);
    }
  return G;
}

// The width and lambda: given (c.kernel_width > 0), or those with the least leave-one-out error
// over the package's images in the working space (`gram`, working_gram's), among widths from a
// quarter to eight times the lights' typical spacing.
std::unique_ptr<KernelInterpolant> fit_kernel(const MethodContext& c,
                                              const std::vector<double>* gram) {
  Directions dirs = directions(c.grid);
  const int n = int(dirs.unique.size());
  const double spacing = typical_spacing(dirs.unique);
  if (c.kernel_width > 0)
    return std::make_unique<KernelInterpolant>(c.grid, std::move(dirs), c.kernel_width,
                                               std::max(c.kernel_lambda, 0.0));
  if (n < 3 || !gram)
    return std::make_unique<KernelInterpolant>(c.grid, std::move(dirs), spacing, 1e-10);
  const cv::Mat G = unique_gram(*gram, dirs);
  double best_e = HUGE_VAL, best_s = spacing, best_l = 1e-6;
  constexpr int kWidths = 24;
  for (int k = 0; k < kWidths; ++k) {
    const double s = spacing * 0.25 * std::pow(32.0, double(k) / (kWidths - 1));
    for (double lambda : {1e-10, 1e-6, 1e-3, 1e-2, 3e-2, 1e-1, 3e-1, 1.0, 3.0}) {
      const cv::Mat Binv = augmented_inverse(dirs.unique, s, lambda);
      if (Binv.empty()) continue;
      const double e = loo_error(Binv, G);
      if (e < best_e) best_e = e, best_s = s, best_l = lambda;
    }
  }
  return std::make_unique<KernelInterpolant>(c.grid, std::move(dirs), best_s, best_l);
}

// kernel weighs every light at once: at most kMaxWeights of them.
Status within_weight_limit(const MethodContext& c) {
  if (c.grid.size() <= kMaxWeights) return {};
  return Error{c.package.path().string() + ": kernel blends at most " +
               std::to_string(kMaxWeights) + " lights; this package has " +
               std::to_string(c.grid.size())};
}

// kernel (every image) or kernel:K (K principal light-space planes), in the context's space.
Expected<std::unique_ptr<FrameProducer>> make(const MethodContext& c) {
  if (Status s = within_weight_limit(c); !s) return s.error();
  std::vector<double> gram;
  const bool compressed = c.parameter > 0 && c.parameter < c.grid.size() - 1;
  if (c.kernel_width <= 0 || compressed) {
    auto g = working_gram(c, c.space);
    if (!g) return g.error();
    gram = std::move(*g);
  }
  auto interpolant = fit_kernel(c, gram.empty() ? nullptr : &gram);
  if (c.space == FitSpace::kLinear && !compressed)
    return weighted_images(c, std::move(interpolant));
  const std::vector<double> moment =
      compressed ? interpolant->query_moment() : std::vector<double>();
  return light_space_images(c, std::move(interpolant), c.space, c.parameter,
                            gram.empty() ? nullptr : &gram, compressed ? &moment : nullptr);
}

// kernel:K as a model file: the light-space planes (half floats) with the basis
// beta_p(l) = sum_g B[p][first g] w_g(l), the interpolant's weights w composed with the
// compression's frame coefficients B (light_space_model's; without compression, one plane per
// unique direction).
Expected<FittedModel> make_model(const MethodContext& c) {
  if (Status s = within_weight_limit(c); !s) return s.error();
  auto g = working_gram(c, c.space);
  if (!g) return g.error();
  const std::vector<double> gram = std::move(*g);
  auto kernel = fit_kernel(c, &gram);
  const bool compressed = c.parameter > 0 && c.parameter < c.grid.size() - 1;
  const std::vector<double> moment = compressed ? kernel->query_moment() : std::vector<double>();
  auto ls = light_space_model(c, c.space, compressed ? c.parameter : 0, &gram, /*codes=*/false,
                              compressed ? &moment : nullptr);
  if (!ls) return ls.error();
  const Directions& dirs = kernel->directions();
  const int n = int(dirs.unique.size());
  FittedModel m;
  m.spec.basis = ModelSpec::Basis::kKernel;
  m.space = c.space;
  m.width = ls->width;
  m.height = ls->height;
  m.source = c.package.path().string();
  m.kernel.width = kernel->tuning().kernel_width;
  m.kernel.lambda = kernel->tuning().kernel_lambda;
  for (const glm::dvec3& d : dirs.unique) m.kernel.directions.push_back(rig_to_rti_direction(d));
  const std::vector<double>&C = kernel->C(), &b = kernel->b();
  if (ls->coefficients.empty()) {  // every unique direction's image a plane
    for (int k = 0; k < n; ++k) m.planes.push_back(std::move(ls->planes[size_t(dirs.first[k])]));
    m.kernel.projection = C;
    m.kernel.offset = b;
  } else {
    const int planes = ls->plane_count();
    m.planes = std::move(ls->planes);
    m.kernel.projection.assign(size_t(planes) * n, 0.0);
    m.kernel.offset.assign(size_t(planes), 0.0);
    for (int p = 0; p < planes; ++p)
      for (int k = 0; k < n; ++k) {
        const double a = ls->coefficients[size_t(p) * ls->lights + dirs.first[size_t(k)]];
        for (int j = 0; j < n; ++j)
          m.kernel.projection[size_t(p) * n + j] += a * C[size_t(k) * n + j];
        m.kernel.offset[size_t(p)] += a * b[size_t(k)];
      }
  }
  m.spec.order = int(m.planes.size()) - 1;
  if (m.spec.order < 1)
    return Error{c.package.path().string() + ": a kernel model needs two or more light directions"};
  return m;
}

// The interpolant on its own (no images: the width is the typical spacing, lambda ~ 0).
// Beyond kMaxWeights lights it is nearest's (the method itself refuses such a package).
std::unique_ptr<Interpolant> make_interpolant(const LightGrid& grid, int) {
  if (grid.size() > kMaxWeights) return find_method("nearest")->make_interpolant(grid, 0);
  Directions dirs = directions(grid);
  const double s = typical_spacing(dirs.unique);
  return std::make_unique<KernelInterpolant>(grid, std::move(dirs), s, 1e-10);
}

}  // namespace

extern constinit const MethodEntry kKernel{
    .name = "kernel",
    .parameter = "K",
    .default_parameter = 0,  // every image; K = the principal light-space planes kept
    .min_parameter = 1,
    .max_parameter = kMaxWeights - 1,
    .description =
        "exact Gaussian-kernel interpolation over every light (signed weights), width by "
        "leave-one-out; kernel:K blends K principal light-space planes",
    // Exact at captured lights only with lambda = 0; leave-one-out picks lambda > 0 on
    // photographs (rti-icon: 0.03).
    .traits = {.exact_at_samples = false,
               .continuous = true,
               .signed_weights = true,
               .reads_all_images = true,
               .default_space = FitSpace::kDisplay,
               .bytes_per_pixel = nullptr},
    // Not yet in eval's default set or the viewer's keys (README).
    .in_default_set = false,
    .make = make,
    .make_interpolant = make_interpolant,
    .make_model = make_model,
};

}  // namespace vlight::lightfield::methods
