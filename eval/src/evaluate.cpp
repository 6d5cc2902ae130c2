#include "vlight/eval/evaluate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <nlohmann/json.hpp>
#include <random>
#include <set>

#include "vlight/capture/synth.h"
#include "vlight/eval/chart.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/progress.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::eval {
namespace fs = std::filesystem;
using namespace vlight::lightfield;
using Clock = std::chrono::steady_clock;

const char* to_string(QuerySet set) {
  switch (set) {
    case QuerySet::kMidpoints:
      return "midpoints";
    case QuerySet::kRandom:
      return "random";
    case QuerySet::kOffPlane:
      return "off_plane";
    case QuerySet::kPath:
      return "path";
  }
  return "?";
}

Expected<QuerySet> parse_query_set(const std::string& text) {
  for (QuerySet s : {QuerySet::kMidpoints, QuerySet::kRandom, QuerySet::kOffPlane, QuerySet::kPath})
    if (text == to_string(s)) return s;
  return Error{"query set '" + text + "': use midpoints, random, off_plane or path"};
}

const char* to_string(Protocol p) {
  switch (p) {
    case Protocol::kTruthScene:
      return "truth_scene";
    case Protocol::kTruthPackage:
      return "truth_package";
    case Protocol::kLeaveOneOut:
      return "leave_one_out";
  }
  return "?";
}

Status EvalOptions::check() const {
  if (methods.empty()) return Error{"methods: none given"};
  for (const auto& m : methods)
    if (auto s = parse_method(m); !s) return Error{"methods: " + s.message()};
  if (max_queries < 1 || max_queries > 100000) return Error{"max_queries: must be in 1..100000"};
  if (timing_runs < 1 || timing_runs > 1000) return Error{"timing_runs: must be in 1..1000"};
  if (!(auto_tolerance_db >= 0 && auto_tolerance_db < 100))
    return Error{"auto_tolerance_db: must be in [0, 100)"};
  if (!(budget_ms >= 0 && budget_ms < 1e9)) return Error{"budget_ms: must be in [0, 1e9)"};
  if (protocol == Protocol::kTruthScene && !truth_scene) return Error{"truth_scene: none given"};
  if (protocol == Protocol::kTruthPackage && truth_package.empty())
    return Error{"truth_package: none given"};
  return {};
}

namespace {

// Every n-th element so that at most `count` remain, in order.
template <class T>
std::vector<T> evenly(const std::vector<T>& v, int count) {
  if (int(v.size()) <= count) return v;
  std::vector<T> out;
  for (int i = 0; i < count; ++i) out.push_back(v[size_t(i) * v.size() / count]);
  return out;
}

bool inside_hull(const std::vector<glm::dvec2>& hull, const glm::dvec2& p) {
  if (hull.size() < 3) return false;
  for (size_t i = 0; i < hull.size(); ++i) {
    const glm::dvec2 a = hull[i], b = hull[(i + 1) % hull.size()];
    if ((b.x - a.x) * (p.y - a.y) - (b.y - a.y) * (p.x - a.x) < 0)
      return false;  // counter-clockwise
  }
  return true;
}

VirtualLight aimed(const LightDomain& d, const glm::dvec3& p, std::optional<double> cone) {
  VirtualLight l;
  l.position = p;
  l.direction = d.object_center - p;
  if (glm::length(l.direction) == 0) l.direction = d.normal;
  l.cone_half_angle_deg = cone;
  return l;
}

// The light of package sample `i` as a query (planar: its position; directional: its direction
// from the object centre).
VirtualLight light_of(const Manifest& m, int i) {
  const LightSample& s = m.lights[i];
  const glm::dvec3 p =
      m.domain.kind == DomainKind::kPlanar ? s.position : m.domain.object_center + s.direction;
  VirtualLight l = aimed(m.domain, p, std::nullopt);
  l.intensity = s.intensity * s.exposure;  // as the photograph was taken
  return l;
}

bool all_finite(const Image& img) {
  for (float v : img.pixels)
    if (!std::isfinite(v)) return false;
  return true;
}

double capped(double db) { return std::isfinite(db) ? std::min(db, 100.0) : 100.0; }

}  // namespace

Expected<std::vector<Query>> make_queries(const Package& package, QuerySet set, int count,
                                          uint32_t seed) {
  const Manifest& m = package.manifest();
  const LightDomain& d = m.domain;
  auto grid = LightGrid::build(d, m.lights);
  if (!grid) return grid.error();
  const bool planar = d.kind == DomainKind::kPlanar;
  std::vector<Query> out;
  auto add = [&](const glm::dvec3& p, std::optional<double> cone) {
    out.push_back({aimed(d, p, cone), to_string(set), -1});
  };
  auto index_to_rig = [&](const glm::dvec3& idx) {
    return planar ? d.origin + idx.x * d.u_axis + idx.y * d.v_axis
                  : d.object_center + glm::normalize(idx);
  };
  if (set == QuerySet::kMidpoints) {
    std::set<std::pair<int, int>> pairs;
    for (int i = 0; i < grid->size(); ++i) {
      int idx[2];
      double dist[2];
      const int n = grid->knn(grid->index_coord(i), 2, idx, dist);
      for (int k = 0; k < n; ++k)
        if (idx[k] != i && dist[k] > 1e-9) pairs.insert({std::min(i, idx[k]), std::max(i, idx[k])});
    }
    for (auto [a, b] : pairs)
      add(index_to_rig(0.5 * (grid->index_coord(a) + grid->index_coord(b))), std::nullopt);
    out = evenly(out, count);
    return out;
  }
  if (set == QuerySet::kRandom) {
    const auto& hull = grid->hull();
    glm::dvec2 lo(1e300), hi(-1e300);
    for (const auto& h : hull) lo = glm::min(lo, h), hi = glm::max(hi, h);
    std::mt19937 rng(seed);
    std::uniform_real_distribution<double> ux(lo.x, hi.x), uy(lo.y, hi.y);
    for (int tries = 0; int(out.size()) < count && tries < 100 * count; ++tries) {
      const glm::dvec2 p(ux(rng), uy(rng));
      if (inside_hull(hull, p)) add(index_to_rig(grid->layout_to_index(p)), std::nullopt);
    }
    if (out.empty())
      return Error{package.path().string() + ": random queries: the lights span no area"};
    return out;
  }
  if (!planar)
    return Error{package.path().string() + ": " + to_string(set) +
                 " queries need a planar package (lights at positions)"};
  // Off the plane: between the light plane and the object, aimed at it, with a cone.
  const double dist = glm::dot(d.normal, d.object_center - d.origin);
  glm::dvec2 lo(1e300), hi(-1e300);
  for (int i = 0; i < grid->size(); ++i)
    lo = glm::min(lo, grid->layout_coord(i)), hi = glm::max(hi, grid->layout_coord(i));
  const glm::dvec2 center = 0.5 * (lo + hi), half = 0.5 * (hi - lo);
  auto at = [&](double u, double v, double z) {
    return d.origin + (center.x + u) * d.u_axis + (center.y + v) * d.v_axis + z * d.normal;
  };
  if (set == QuerySet::kOffPlane) {
    for (double f : {1.0 / 6, 1.0 / 3, 0.5})
      for (double v : {-1.0 / 3, 0.0, 1.0 / 3})
        for (double u : {-1.0 / 3, 0.0, 1.0 / 3}) add(at(u * half.x, v * half.y, f * dist), 30.0);
    out = evenly(out, count);
    return out;
  }
  // A smooth path: a Lissajous figure at a third of the distance.
  const int n = std::max(count, 2);
  for (int i = 0; i < n; ++i) {
    const double t = double(i) / n * 2 * M_PI;
    add(at(0.5 * half.x * std::sin(t), 0.5 * half.y * std::sin(2 * t + 0.7), dist / 3), 30.0);
  }
  return out;
}

namespace {

struct Frame {
  Expected<FrameInfo> info = Error{};
  Image image;
};

Expected<Relighter> make_relighter(const Package& pkg, const std::string& method,
                                   const EvalOptions& o, std::vector<int> lights = {}) {
  RelightOptions ro;
  ro.method = *parse_method(method);
  ro.space = o.space;
  ro.lights = std::move(lights);
  ro.model_file = o.model_file;
  return Relighter::create(pkg, ro);
}

// The stability cases of one method (DESIGN.md "Failure cases"), each with its result.
std::vector<CaseResult> stability_cases(const Package& pkg, const std::string& method,
                                        const EvalOptions& o, Relighter& base) {
  const Manifest& m = pkg.manifest();
  const LightDomain& d = m.domain;
  const bool planar = d.kind == DomainKind::kPlanar;
  std::vector<CaseResult> cases;
  const int n = pkg.size();
  glm::dvec3 lo(1e300), hi(-1e300), mean(0.0);
  for (int i = 0; i < n; ++i) {
    const glm::dvec3 p = light_of(m, i).position;
    lo = glm::min(lo, p), hi = glm::max(hi, p), mean += p / double(n);
  }
  const double dist = glm::dot(d.normal, d.object_center - d.origin);
  auto run = [&](Relighter& r, const std::string& name, const VirtualLight& l,
                 const Image* reference, const std::string& note) {
    CaseResult c;
    c.name = name;
    c.note = note;
    Image out;
    auto info = r.render(l, &out);
    if (!info) {
      c.status = "error: " + info.message();
      c.finite = true;
    } else {
      c.status = to_string(info->query.status);
      c.finite = all_finite(out);
      if (reference && c.finite)
        if (auto q = compare(out, *reference)) c.psnr_srgb8_db = capped(q->psnr_srgb8_db);
    }
    cases.push_back(c);
  };
  auto failed = [&](const std::string& name, const std::string& why) {
    CaseResult c;
    c.name = name;
    c.status = "error: " + why;
    cases.push_back(c);
  };
  if (planar) {
    VirtualLight par;
    par.position = mean + dist / 3 * d.normal;
    par.direction = d.u_axis;
    run(base, "parallel", par, nullptr, "direction parallel to the light plane");
    run(base, "behind_plane", aimed(d, mean - 0.3 * dist * d.normal, std::nullopt), nullptr,
        "the light behind the light plane (camera side), aimed at the object");
  } else {
    run(base, "behind_plane", aimed(d, d.object_center - (mean - d.object_center), std::nullopt),
        nullptr, "a direction from the far hemisphere");
  }
  // Far outside the captured hull (on the plane, or at a grazing direction).
  const glm::dvec3 far =
      planar ? mean + 3.0 * (hi - mean) - glm::dot(3.0 * (hi - mean), d.normal) * d.normal
             : d.object_center + glm::normalize(glm::dvec3(1.0, 0.0, -0.05));
  run(base, "outside_hull", aimed(d, far, std::nullopt), nullptr, "clamped to the hull");
  // A sparse region: the lights on one side removed; a removed light's image is the reference.
  {
    const glm::dvec3 axis = planar ? d.u_axis : glm::dvec3(1, 0, 0);
    std::vector<double> us;
    for (int i = 0; i < n; ++i) us.push_back(glm::dot(light_of(m, i).position - mean, axis));
    std::vector<double> sorted = us;
    std::sort(sorted.begin(), sorted.end());
    const double median_u = sorted[sorted.size() / 2];
    std::vector<int> kept;
    int removed = -1;
    for (int i = 0; i < n; ++i)
      if (us[i] <= median_u) kept.push_back(i);
    // The removed light in the middle of the removed region.
    double target = (median_u + sorted.back()) / 2, bestd = 1e300;
    for (int i = 0; i < n; ++i)
      if (us[i] > median_u && std::abs(us[i] - target) < bestd)
        bestd = std::abs(us[i] - target), removed = i;
    if (removed >= 0 && !kept.empty()) {
      auto r = make_relighter(pkg, method, o, kept);
      auto ref = pkg.image(removed);
      if (!r)
        failed("sparse_region", r.message());
      else if (!ref)
        failed("sparse_region", ref.message());
      else {
        Image reference = to_float(**ref);
        run(*r, "sparse_region", light_of(m, removed), &reference,
            "half the lights removed; the reference is a removed light's photograph");
      }
    } else {
      failed("sparse_region", "too few lights to remove a region");
    }
  }
  // One image only; the reference is another light's photograph.
  {
    int center = 0, other = n > 1 ? 1 : 0;
    double best = 1e300;
    for (int i = 0; i < n; ++i) {
      const double dd = glm::length(light_of(m, i).position - mean);
      if (dd < best) best = dd, center = i;
    }
    other = center == 0 ? std::min(1, n - 1) : 0;
    auto r = make_relighter(pkg, method, o, {center});
    if (!r) {
      failed("single_image", r.message());
    } else {
      auto ref = pkg.image(other);
      Image reference = ref ? to_float(**ref) : Image();
      run(*r, "single_image", light_of(m, other), ref ? &reference : nullptr,
          "one light in the database; the reference is another light's photograph");
    }
  }
  // Duplicate lights: the first three twice; compared with the same method without duplicates.
  {
    std::vector<int> lights;
    for (int i = 0; i < n; ++i) lights.push_back(i);
    for (int i = 0; i < std::min(3, n); ++i) lights.push_back(i);
    auto r = make_relighter(pkg, method, o, lights);
    if (!r) {
      failed("duplicate_lights", r.message());
    } else {
      const VirtualLight l =
          aimed(d, 0.5 * (light_of(m, 0).position + light_of(m, std::min(1, n - 1)).position),
                std::nullopt);
      Image without;
      if (base.render(l, &without))
        run(*r, "duplicate_lights", l, &without, "against the same method without the duplicates");
    }
  }
  return cases;
}

}  // namespace

Expected<Report> evaluate(const Package& pkg, const EvalOptions& o) {
  if (Status s = o.check(); !s) return s.error();
  const auto start = Clock::now();
  const Manifest& m = pkg.manifest();
  Report report;
  report.package = pkg.path().string();
  report.width = m.camera.width;
  report.height = m.camera.height;
  report.lights = pkg.size();
  report.domain = to_string(m.domain.kind);
  report.protocol = o.protocol;
  report.auto_tolerance_db = o.auto_tolerance_db;
  if (!o.model_file.empty()) report.model_file = std::filesystem::absolute(o.model_file);

  // The queries and where their references come from.
  std::optional<capture::SynthRenderer> truth_renderer;
  std::optional<Package> truth_pkg;
  if (o.protocol == Protocol::kTruthScene) {
    auto r = capture::SynthRenderer::create(*o.truth_scene);
    if (!r) return r.error();
    if (r->camera().width != m.camera.width || r->camera().height != m.camera.height)
      return Error{"truth scene " +
                   (o.truth_scene->source.empty() ? std::string("(the sample scene)")
                                                  : o.truth_scene->source.string()) +
                   ": camera: " + std::to_string(r->camera().width) + "x" +
                   std::to_string(r->camera().height) + ", the package's " +
                   std::to_string(m.camera.width) + "x" + std::to_string(m.camera.height)};
    truth_renderer.emplace(std::move(*r));
    if (!o.custom_queries.empty()) {
      for (const auto& l : o.custom_queries) report.queries.push_back({l, "custom", -1});
    } else {
      for (QuerySet s : o.sets) {
        auto q = make_queries(pkg, s,
                              s == QuerySet::kPath ? std::max(o.max_queries, 24) : o.max_queries);
        if (!q) return q.error();
        report.queries.insert(report.queries.end(), q->begin(), q->end());
      }
    }
  } else if (o.protocol == Protocol::kTruthPackage) {
    auto t = Package::open(o.truth_package);
    if (!t) return t.error();
    if (t->manifest().camera.width != m.camera.width ||
        t->manifest().camera.height != m.camera.height)
      return Error{o.truth_package.string() + ": camera: not the size of the package's"};
    truth_pkg.emplace(std::move(*t));
    truth_pkg->set_cache_budget(pkg.cache_budget());  // streamed through the same budget
    std::vector<int> idx;
    for (int i = 0; i < truth_pkg->size(); ++i) idx.push_back(i);
    for (int i : evenly(idx, o.max_queries))
      report.queries.push_back({light_of(truth_pkg->manifest(), i), "truth_package", i});
  } else {
    if (pkg.size() < 2)
      return Error{pkg.path().string() + ": leave-one-out needs at least two lights"};
    std::vector<int> idx;
    for (int i = 0; i < pkg.size(); ++i) idx.push_back(i);
    for (int i : o.held_out)
      if (i < 0 || i >= pkg.size())
        return Error{pkg.path().string() + ": held-out light " + std::to_string(i) +
                     ": no such light"};
    for (int i : o.held_out.empty() ? evenly(idx, o.max_queries) : o.held_out)
      report.queries.push_back({light_of(m, i), "leave_one_out", i});
  }
  if (report.queries.empty()) return Error{"no queries"};

  const int nq = int(report.queries.size()), nm = int(o.methods.size());
  report.methods.resize(nm);
  std::vector<std::optional<Relighter>> relighters(nm);
  for (int k = 0; k < nm; ++k) {
    // Named as measured: a global space (--space) is part of each method's name.
    MethodSpec spec = *parse_method(o.methods[k]);
    if (o.space) spec.space = o.space;
    report.methods[k].method = spec.name();
    const auto t0 = Clock::now();
    auto r = make_relighter(pkg, o.methods[k], o);
    report.methods[k].start_seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    if (r) {
      report.methods[k].tuning = r->tuning();
      relighters[k].emplace(std::move(*r));
    } else {
      report.methods[k].error = r.message();
    }
  }
  Progress progress("eval", int64_t(nq) * nm, o.progress);
  std::vector<double> sum8(nm, 0), sumlin(nm, 0), sumssim(nm, 0);
  std::vector<std::map<std::string, std::array<double, 4>>> per_set(nm);  // sums and count
  std::vector<Image> prev(nm);
  Image prev_truth;
  std::vector<double> pop(nm, -1e300);
  bool have_path = false;
  // The ghost measure's lit and shadowed levels per query: each pixel's brightest and darkest
  // luminance over the 4 captured images nearest the query (not the held-out one).
  auto all_lights = LightGrid::build(pkg.manifest().domain, pkg.manifest().lights);
  std::vector<double> ghost_sum(nm, 0);
  int ghost_queries = 0;
  for (int qi = 0; qi < nq; ++qi) {
    const Query& q = report.queries[qi];
    Image reference;
    if (truth_renderer) {
      reference = truth_renderer->render(q.light);
    } else if (truth_pkg) {
      auto img = truth_pkg->image(q.held_out);
      if (!img) return img.error();
      reference = to_float(**img);
      truth_pkg->trim({});  // a copy is kept: the cached image may go
    } else {
      auto img = pkg.image(q.held_out);
      if (!img) return img.error();
      reference = to_float(**img);
    }
    const bool path = q.set == "path";
    Image lit, dark;
    if (all_lights) {
      const LightQuery lq = all_lights->query(q.light);
      int idx[5];
      double dist[5];
      const int n = lq.lit ? all_lights->knn(lq.index_point, 5, idx, dist) : 0;
      for (int i = 0, used = 0; i < n && used < 4; ++i) {
        if (o.protocol == Protocol::kLeaveOneOut && idx[i] == q.held_out) continue;
        auto img = pkg.image(idx[i]);
        if (!img) return img.error();
        const Image y = luminance(to_float(**img));
        if (used++ == 0) {
          lit = y, dark = y;
          continue;
        }
        for (size_t p = 0; p < y.pixels.size(); ++p) {
          lit.pixels[p] = std::max(lit.pixels[p], y.pixels[p]);
          dark.pixels[p] = std::min(dark.pixels[p], y.pixels[p]);
        }
      }
    }
    if (!lit.empty()) ++ghost_queries;
    for (int k = 0; k < nm; ++k) {
      MethodResult& res = report.methods[k];
      progress.advance();
      if (!res.error.empty()) continue;
      Image out;
      const FittedModel* fitted = relighters[k]->model();
      if (o.protocol == Protocol::kLeaveOneOut && fitted &&
          fitted->spec.basis == ModelSpec::Basis::kNeural) {
        res.error =
            "leave-one-out: a trained model has seen every light (measure it with --truth or "
            "--truth-scene)";
        continue;
      }
      if (o.protocol == Protocol::kLeaveOneOut && fitted) {
        // Fitted methods: the fit of all the other lights, in closed form from the full fit.
        auto predicted = predict_left_out(*relighters[k]->model(), pkg, q.held_out);
        if (!predicted) return predicted.error();
        out = std::move(*predicted);
      } else if (o.protocol == Protocol::kLeaveOneOut) {
        std::vector<int> rest;
        for (int i = 0; i < pkg.size(); ++i)
          if (i != q.held_out) rest.push_back(i);
        auto r = make_relighter(pkg, o.methods[k], o, rest);
        if (!r) {
          res.error = "leave-one-out: " + r.message();
          continue;
        }
        auto info = r->render(q.light, &out);
        if (!info) return info.error();
      } else {
        auto info = relighters[k]->render(q.light, &out);
        if (!info) return info.error();
      }
      auto quality = compare(out, reference);
      if (!quality) return quality.error();
      const double p8 = capped(quality->psnr_srgb8_db), pl = capped(quality->psnr_linear_db);
      sum8[k] += p8;
      sumlin[k] += pl;
      sumssim[k] += quality->ssim;
      if (!lit.empty()) ghost_sum[k] += ghost_share(out, reference, lit, dark);
      auto& ps = per_set[k][q.set];
      ps[0] += p8, ps[1] += pl, ps[2] += quality->ssim, ps[3] += 1;
      if (res.worst_query < 0 || p8 < res.worst_psnr_srgb8_db)
        res.worst_psnr_srgb8_db = p8, res.worst_query = qi;
      if (path) {
        // Stability: the method's frame-to-frame change beyond the truth's own.
        if (!prev[k].empty() && !prev_truth.empty()) {
          const double excess =
              mean_abs_change_srgb8(out, prev[k]) - mean_abs_change_srgb8(reference, prev_truth);
          pop[k] = std::max(pop[k], excess);
          have_path = true;
        }
        prev[k] = std::move(out);
      }
    }
    if (path) prev_truth = std::move(reference);
  }
  progress.finish();

  // Timing (median after warm-up), memory, stability cases. Leave-one-out's queries stand at
  // captured lights, where the whole package's relighter returns a photograph (no per-pixel
  // work for flow, depth-shadows or nearfield): it is timed halfway from the first query's
  // light to the nearest other captured light (no captured light can stand at that midpoint:
  // it would be nearer still), between captured lights as a moving flashlight is.
  VirtualLight timed = report.queries[0].light;
  if (o.protocol == Protocol::kLeaveOneOut) {
    const Manifest& m = pkg.manifest();
    const VirtualLight& a = report.queries[0].light;
    double best = HUGE_VAL;
    for (int j = 0; j < pkg.size(); ++j) {
      if (j == report.queries[0].held_out) continue;
      const VirtualLight b = light_of(m, j);
      const double d = glm::length(b.position - a.position);
      if (!(d > 1e-9 && d < best)) continue;  // duplicates of the light: not between lights
      const glm::dvec3 da = a.direction / glm::length(a.direction),
                       db = b.direction / glm::length(b.direction), dm = da + db;
      best = d;
      timed.position = 0.5 * (a.position + b.position);
      timed.direction = glm::length(dm) > 1e-9 && std::isfinite(glm::length(dm)) ? dm : da;
    }
  }
  for (int k = 0; k < nm; ++k) {
    MethodResult& res = report.methods[k];
    if (!relighters[k]) continue;
    if (res.error.empty()) {
      res.mean = {sum8[k] / nq, sumlin[k] / nq, sumssim[k] / nq};
      for (auto& [name, s] : per_set[k])
        res.per_set[name] = {s[0] / s[3], s[1] / s[3], s[2] / s[3]};
      if (have_path) res.pop = std::max(0.0, pop[k]);
      if (ghost_queries > 0) res.ghost = ghost_sum[k] / ghost_queries;
    }
    Relighter& r = *relighters[k];
    Image out;
    VirtualLight l = timed;
    std::vector<double> ms;
    for (int i = 0; i < 2 + o.timing_runs; ++i) {
      l.position += glm::dvec3(1e-6, 0, 0);  // a moving light
      const auto t0 = Clock::now();
      (void)r.render(l, &out);
      if (i >= 2)
        ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    }
    std::sort(ms.begin(), ms.end());
    res.ms_per_frame = ms[ms.size() / 2];
    // What an interactive viewer of this method holds: the fitted planes, or every image.
    res.bytes_held = r.bytes_held();
    if (!r.model()) res.bytes_held += uint64_t(pkg.size()) * pkg.image_bytes();
    res.cases = stability_cases(pkg, o.methods[k], o, r);
  }

  // The Pareto front and the cheapest method within the tolerance of the best.
  std::vector<ChartPoint> points;
  std::vector<int> point_method;
  for (int k = 0; k < nm; ++k)
    if (report.methods[k].error.empty()) {
      points.push_back({report.methods[k].method, report.methods[k].ms_per_frame,
                        report.methods[k].mean.psnr_srgb8_db});
      point_method.push_back(k);
    }
  for (int i : pareto_front(points)) report.methods[point_method[i]].pareto = true;
  int best = -1, pick = -1;
  report.budget_ms = o.budget_ms;
  std::vector<int> affordable;
  for (int k : point_method)
    if (o.budget_ms <= 0 || report.methods[k].ms_per_frame <= o.budget_ms) affordable.push_back(k);
  for (int k : affordable)
    if (best < 0 || report.methods[k].mean.psnr_srgb8_db > report.methods[best].mean.psnr_srgb8_db)
      best = k;
  if (best < 0 && !point_method.empty()) {
    char buf[128];
    std::snprintf(buf, sizeof(buf), "no method renders a frame within the budget of %g ms",
                  o.budget_ms);
    report.auto_reason = buf;
  } else if (best >= 0) {
    for (int k : affordable)
      if (report.methods[k].mean.psnr_srgb8_db >=
              report.methods[best].mean.psnr_srgb8_db - o.auto_tolerance_db &&
          (pick < 0 || report.methods[k].ms_per_frame < report.methods[pick].ms_per_frame))
        pick = k;
    const MethodResult& b = report.methods[best];
    const MethodResult& p = report.methods[pick];
    char buf[512];
    if (pick == best)
      std::snprintf(buf, sizeof(buf),
                    "%s is the most accurate (%.2f dB) and no method within %.2f dB of it is "
                    "faster (%.2f ms per frame)",
                    p.method.c_str(), p.mean.psnr_srgb8_db, o.auto_tolerance_db, p.ms_per_frame);
    else
      std::snprintf(buf, sizeof(buf),
                    "%s (%.2f dB, %.2f ms per frame) is within %.2f dB of the most accurate, %s "
                    "(%.2f dB, %.2f ms), and the cheapest of those",
                    p.method.c_str(), p.mean.psnr_srgb8_db, p.ms_per_frame, o.auto_tolerance_db,
                    b.method.c_str(), b.mean.psnr_srgb8_db, b.ms_per_frame);
    report.auto_method = p.method;
    report.auto_reason = buf;
    if (o.budget_ms > 0) {
      std::snprintf(buf, sizeof(buf), " (among the methods within %g ms per frame)", o.budget_ms);
      report.auto_reason += buf;
    }
  }
  report.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return report;
}

std::vector<std::string> auto_candidates(const Package& package,
                                         const std::filesystem::path& model_file) {
  std::vector<std::string> names = default_method_names(package.manifest().domain.kind);
  const std::vector<std::string> more = {"kernel", "kernel:24", "delaunay@display",
                                         "knn:4@display"};
  for (const std::string& n : more) {
    if (n == "kernel:24" && package.size() <= 25) continue;
    if (std::find(names.begin(), names.end(), n) == names.end()) names.push_back(n);
  }
  // flow when the package keeps its fields (vlight prepare --flow): estimating them for every
  // leave-one-out layout would take minutes.
  if (package.manifest().flow) names.push_back("flow");
  // depth-shadows when the package has a depth map (synthetic ones do).
  if (package.manifest().depth) names.push_back("depth-shadows");
  if (!model_file.empty()) {
    names.push_back("neural");
    auto model = read_model_exr(model_file);  // unreadable: neural reports why
    if (model && !model->neural.student.empty()) names.push_back("neural-student");
  }
  return names;
}

Expected<Recommendation> recommendation(const Report& report) {
  if (report.auto_method.empty())
    return Error{report.package + ": no method to recommend" +
                 (report.auto_reason.empty() ? std::string() : ": " + report.auto_reason)};
  for (const MethodResult& m : report.methods) {
    if (m.method != report.auto_method) continue;
    Recommendation r;
    r.method = m.method;
    r.kernel_width = m.tuning.kernel_width;
    r.kernel_lambda = m.tuning.kernel_lambda;
    if (auto spec = parse_method(m.method); spec && spec->traits().trained)
      r.model = report.model_file.string();
    r.psnr_srgb8_db = m.mean.psnr_srgb8_db;
    r.psnr_linear_db = m.mean.psnr_linear_db;
    r.ms_per_frame = m.ms_per_frame;
    r.protocol = to_string(report.protocol);
    r.queries = int(report.queries.size());
    r.budget_ms = report.budget_ms;
    r.reason = report.auto_reason;
    const std::time_t now = std::time(nullptr);
    char buf[32];
    std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
    r.created = buf;
    return r;
  }
  return Error{"internal: the auto choice is not among the report's methods"};
}

namespace {
nlohmann::json quality_json(const Quality& q) {
  return {
      {"psnr_srgb8_db", q.psnr_srgb8_db}, {"psnr_linear_db", q.psnr_linear_db}, {"ssim", q.ssim}};
}
nlohmann::json vec_json(const glm::dvec3& v) { return {v.x, v.y, v.z}; }
}  // namespace

std::string report_json(const Report& r) {
  nlohmann::json j;
  j["format"] = "vlight.eval";
  j["version"] = 1;
  j["package"] = r.package;
  j["width"] = r.width;
  j["height"] = r.height;
  j["lights"] = r.lights;
  j["domain"] = r.domain;
  j["protocol"] = to_string(r.protocol);
  j["seconds"] = r.seconds;
  nlohmann::json queries = nlohmann::json::array();
  for (const Query& q : r.queries) {
    nlohmann::json e = {{"set", q.set},
                        {"position", vec_json(q.light.position)},
                        {"direction", vec_json(q.light.direction)}};
    e["cone_deg"] = q.light.cone_half_angle_deg ? nlohmann::json(*q.light.cone_half_angle_deg)
                                                : nlohmann::json(nullptr);
    if (q.held_out >= 0) e["held_out"] = q.held_out;
    queries.push_back(e);
  }
  j["queries"] = queries;
  nlohmann::json methods = nlohmann::json::array();
  for (const MethodResult& m : r.methods) {
    nlohmann::json e = {{"method", m.method}};
    if (!m.error.empty()) {
      e["error"] = m.error;
    } else {
      e["mean"] = quality_json(m.mean);
      nlohmann::json sets;
      for (const auto& [name, q] : m.per_set) sets[name] = quality_json(q);
      e["per_set"] = sets;
      e["worst"] = {{"psnr_srgb8_db", m.worst_psnr_srgb8_db}, {"query", m.worst_query}};
      e["pop"] = m.pop ? nlohmann::json(*m.pop) : nlohmann::json(nullptr);
      e["ghost_pct"] = m.ghost ? nlohmann::json(100 * *m.ghost) : nlohmann::json(nullptr);
      e["pareto"] = m.pareto;
    }
    e["ms_per_frame"] = m.ms_per_frame;
    e["start_seconds"] = m.start_seconds;
    if (m.tuning.kernel_width > 0)
      e["kernel"] = {{"width", m.tuning.kernel_width}, {"lambda", m.tuning.kernel_lambda}};
    e["bytes_held"] = m.bytes_held;
    nlohmann::json cases = nlohmann::json::array();
    for (const CaseResult& c : m.cases) {
      nlohmann::json ce = {
          {"name", c.name}, {"status", c.status}, {"finite", c.finite}, {"note", c.note}};
      ce["psnr_srgb8_db"] =
          c.psnr_srgb8_db ? nlohmann::json(*c.psnr_srgb8_db) : nlohmann::json(nullptr);
      cases.push_back(ce);
    }
    e["cases"] = cases;
    methods.push_back(e);
  }
  j["methods"] = methods;
  j["auto"] = {
      {"method", r.auto_method}, {"reason", r.auto_reason}, {"tolerance_db", r.auto_tolerance_db}};
  return j.dump(2, ' ', false, nlohmann::json::error_handler_t::replace);
}

std::string report_markdown(const Report& r, const std::string& chart_file) {
  std::string s;
  char buf[512];
  std::snprintf(buf, sizeof(buf),
                "# vlight eval: %s\n\n%dx%d, %d lights (%s), protocol %s, %zu queries, %.1f s.\n\n",
                r.package.c_str(), r.width, r.height, r.lights, r.domain.c_str(),
                to_string(r.protocol), r.queries.size(), r.seconds);
  s += buf;
  s += "| method | PSNR sRGB8 (dB) | PSNR linear (dB) | SSIM | worst (dB) | ms/frame | MB held | "
       "pop | ghost % | Pareto |\n";
  s += "|---|---|---|---|---|---|---|---|---|---|\n";
  for (const MethodResult& m : r.methods) {
    if (!m.error.empty()) {
      s += "| " + m.method + " | not available: " + m.error + " | | | | | | | | |\n";
      continue;
    }
    char ghost[16] = "-";
    if (m.ghost) std::snprintf(ghost, sizeof ghost, "%.2f", 100 * *m.ghost);
    std::snprintf(
        buf, sizeof(buf), "| %s | %.2f | %.2f | %.4f | %.2f | %.2f | %.1f | %s | %s | %s |\n",
        m.method.c_str(), m.mean.psnr_srgb8_db, m.mean.psnr_linear_db, m.mean.ssim,
        m.worst_psnr_srgb8_db, m.ms_per_frame, m.bytes_held / 1e6,
        m.pop ? (std::to_string(*m.pop).substr(0, 5)).c_str() : "-", ghost, m.pareto ? "yes" : "");
    s += buf;
  }
  if (!r.auto_method.empty()) s += "\n**auto**: " + r.auto_method + ": " + r.auto_reason + ".\n";
  if (!chart_file.empty()) s += "\n![accuracy against speed](" + chart_file + ")\n";
  s += "\n## Where each method breaks\n\n| method | case | status | finite | PSNR (dB) | note "
       "|\n|---|---|---|---|---|---|\n";
  for (const MethodResult& m : r.methods)
    for (const CaseResult& c : m.cases) {
      std::snprintf(buf, sizeof(buf), "| %s | %s | %s | %s | %s | %s |\n", m.method.c_str(),
                    c.name.c_str(), c.status.c_str(), c.finite ? "yes" : "**no**",
                    c.psnr_srgb8_db ? std::to_string(*c.psnr_srgb8_db).substr(0, 5).c_str() : "-",
                    c.note.c_str());
      s += buf;
    }
  return s;
}

}  // namespace vlight::eval
