// vlight.evaluate and vlight.auto (eval/evaluate.h: the numbers of `vlight eval --json`), the
// metrics (eval/metrics.h) and the method registry (lightfield/methods.h).
#include "vlight/eval/evaluate.h"

#include "bindings.h"
#include "vlight/capture/scene.h"
#include "vlight/eval/metrics.h"
#include "vlight/lightfield/pose_path.h"

namespace vlight::python {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

namespace {

// `vlight eval`'s options for these arguments (apps/cmd_eval.cpp).
eval::EvalOptions eval_options(const Package& package, const py::object& methods,
                               const py::object& protocol, const py::object& truth,
                               const py::object& truth_scene, const py::object& queries,
                               const py::object& sets, int max_queries, int runs, double tolerance,
                               double budget_ms, const py::object& space, const py::object& model,
                               const py::object& held_out, bool automatic) {
  eval::EvalOptions o;
  if (!model.is_none()) o.model_file = cast_argument<fs::path>(model, "model");
  if (!methods.is_none()) {
    o.methods = cast_argument<std::vector<std::string>>(methods, "methods");
    for (const auto& name : o.methods)
      if (auto s = parse_method(name); !s) raise_value("methods", s.message());
    if (o.methods.empty()) raise_value("methods", "empty (None = the default set)");
  } else if (automatic) {
    o.methods = eval::auto_candidates(package, o.model_file);
  }
  if (max_queries < 1 || max_queries > 100000) raise_value("max_queries", "in [1, 100000]");
  if (runs < 1 || runs > 1000) raise_value("runs", "in [1, 1000]");
  if (!(tolerance >= 0 && tolerance <= 99)) raise_value("tolerance", "in [0, 99] dB");
  if (!(budget_ms >= 0 && budget_ms <= 1e6)) raise_value("budget_ms", "in [0, 1e6] (0 = none)");
  o.max_queries = max_queries;
  o.timing_runs = runs;
  o.auto_tolerance_db = tolerance;
  o.budget_ms = budget_ms;
  if (!space.is_none()) {
    auto s = parse_fit_space(cast_argument<std::string>(space, "space"));
    if (!s) raise_value("space", s.message());
    o.space = *s;
  }
  if (!held_out.is_none()) {
    for (const py::handle& i : cast_argument<py::iterable>(held_out, "held_out")) {
      if (o.held_out.size() >= size_t(kMaxLights))
        raise_value("held_out", "more than " + std::to_string(kMaxLights) + " lights");
      const int index = cast_argument<int>(i, "held_out");
      if (index < 0 || index >= package.size())
        raise_value("held_out", std::to_string(index) + " is not a light of the package");
      o.held_out.push_back(index);
    }
  }
  // The protocol: named, or what truth / truth_scene imply (the command line's rule).
  std::string p = protocol.is_none() ? "" : cast_argument<std::string>(protocol, "protocol");
  if (p.empty())
    p = !truth.is_none()         ? "truth_package"
        : !truth_scene.is_none() ? "truth_scene"
                                 : "leave_one_out";
  if (p == "leave_one_out") {
    o.protocol = eval::Protocol::kLeaveOneOut;
    if (!truth.is_none() || !truth_scene.is_none())
      raise_value("protocol", "leave_one_out takes neither truth nor truth_scene");
  } else if (p == "truth_package") {
    if (truth.is_none()) raise_value("truth", "truth_package needs the ground-truth package");
    o.protocol = eval::Protocol::kTruthPackage;
    o.truth_package = cast_argument<fs::path>(truth, "truth");
  } else if (p == "truth_scene") {
    if (truth_scene.is_none())
      raise_value("truth_scene", "truth_scene needs a scene: 'sample', 'dome' or a scene file");
    o.protocol = eval::Protocol::kTruthScene;
    const std::string scene = cast_argument<fs::path>(truth_scene, "truth_scene").string();
    const Camera& c = package.manifest().camera;
    if (scene == "sample") {  // the embedded scenes at the package's size, as it was made
      o.truth_scene = capture::sample_scene(c.width, c.height);
    } else if (scene == "dome") {
      o.truth_scene = capture::dome_scene(c.width, c.height);
    } else {
      o.truth_scene = value_or_raise(capture::load_scene_or_embedded(scene));
    }
    if (!queries.is_none()) {
      const fs::path file = cast_argument<fs::path>(queries, "queries");
      o.custom_queries = value_or_raise(read_pose_path(file, std::nullopt));
    }
  } else {
    raise_value("protocol", "'" + p + "': leave_one_out, truth_package or truth_scene");
  }
  if (!queries.is_none() && o.protocol != eval::Protocol::kTruthScene)
    raise_value("queries", "for the truth_scene protocol");
  if (!sets.is_none()) {
    if (o.protocol != eval::Protocol::kTruthScene)
      raise_value("sets", "for the truth_scene protocol");
    o.sets.clear();
    for (const auto& s : cast_argument<std::vector<std::string>>(sets, "sets")) {
      auto q = eval::parse_query_set(s);
      if (!q) raise_value("sets", q.message());
      o.sets.push_back(*q);
    }
  }
  return o;
}

py::object run_eval(const PackageHandle& p, eval::EvalOptions o, const py::object& progress,
                    bool save) {
  ProgressArgument bars(progress);
  o.progress = bars.on_stderr();
  Expected<eval::Report> report = Error{};
  Status saved;
  {
    py::gil_scoped_release nogil;
    report = eval::evaluate(*p.package, o);
    if (report && save) {
      auto rec = eval::recommendation(*report);
      saved = rec ? save_recommendation(p.package->path(), *rec) : Status(rec.error());
    }
  }
  bars.rethrow();
  const eval::Report r = value_or_raise(std::move(report));
  raise_if(saved);
  return json_to_python(eval::report_json(r));
}

Image image_argument(const py::handle& value, const char* name) {
  auto a = py::array_t<float, py::array::c_style | py::array::forcecast>::ensure(value);
  if (!a || (a.ndim() != 2 && a.ndim() != 3) || a.size() == 0)
    raise_value(name, "an image: a non-empty (H, W) or (H, W, C) array");
  Image img(int(a.shape(1)), int(a.shape(0)), a.ndim() == 3 ? int(a.shape(2)) : 1);
  std::copy(a.data(), a.data() + a.size(), img.pixels.begin());
  return img;
}

const char* kEvalArgs =
    "methods: stable names (vlight.methods()); None: the default set the package can have.\n"
    "protocol: 'leave_one_out' (each held-out photograph predicted from the others; the "
    "default), 'truth_package' (truth: a package whose lights are the queries) or "
    "'truth_scene' (truth_scene: 'sample', 'dome' or a scene file rendered at the queries: "
    "sets of 'midpoints', 'random', 'off_plane', 'path', or queries: a pose CSV).\n"
    "max_queries: queries per set (leave-one-out: lights, evenly spaced); held_out: the lights "
    "to hold out instead.\n"
    "runs: timed frames per method; tolerance: the auto choice's dB; budget_ms: the auto "
    "choice only within this time per frame (0: none).\n"
    "space: every method's working space ('linear', 'display'); model: neural's model file.\n"
    "progress: None, True (bars on stderr) or callable(label, done, total).";

}  // namespace

void bind_evaluate(py::module_& m) {
  m.def(
      "evaluate",
      [](const PackageHandle& p, const py::object& methods, const py::object& protocol,
         const py::object& truth, const py::object& truth_scene, const py::object& queries,
         const py::object& sets, int max_queries, int runs, double tolerance, double budget_ms,
         const py::object& space, const py::object& model, const py::object& held_out,
         const py::object& progress) {
        return run_eval(
            p,
            eval_options(*p.package, methods, protocol, truth, truth_scene, queries, sets,
                         max_queries, runs, tolerance, budget_ms, space, model, held_out, false),
            progress, false);
      },
      py::arg("package"), py::arg("methods") = py::none(), py::arg("protocol") = py::none(),
      py::arg("truth") = py::none(), py::arg("truth_scene") = py::none(),
      py::arg("queries") = py::none(), py::arg("sets") = py::none(), py::arg("max_queries") = 32,
      py::arg("runs") = 7, py::arg("tolerance") = 0.25, py::arg("budget_ms") = 0.0,
      py::arg("space") = py::none(), py::arg("model") = py::none(),
      py::arg("held_out") = py::none(), py::arg("progress") = py::none(),
      (std::string("Compares relighting methods on a package, as `vlight eval --json`: the "
                   "same report (every number) as Python objects.\n\n") +
       kEvalArgs)
          .c_str());
  m.def(
      "auto",
      [](const PackageHandle& p, const py::object& methods, const py::object& protocol,
         const py::object& truth, const py::object& truth_scene, const py::object& queries,
         const py::object& sets, int max_queries, int runs, double tolerance, double budget_ms,
         const py::object& space, const py::object& model, const py::object& held_out,
         const py::object& progress, bool save) {
        return run_eval(
            p,
            eval_options(*p.package, methods, protocol, truth, truth_scene, queries, sets,
                         max_queries, runs, tolerance, budget_ms, space, model, held_out, true),
            progress, save);
      },
      py::arg("package"), py::arg("methods") = py::none(), py::arg("protocol") = py::none(),
      py::arg("truth") = py::none(), py::arg("truth_scene") = py::none(),
      py::arg("queries") = py::none(), py::arg("sets") = py::none(), py::arg("max_queries") = 32,
      py::arg("runs") = 7, py::arg("tolerance") = 0.25, py::arg("budget_ms") = 0.0,
      py::arg("space") = py::none(), py::arg("model") = py::none(),
      py::arg("held_out") = py::none(), py::arg("progress") = py::none(), py::arg("save") = false,
      (std::string("`vlight eval --auto [--save]`: evaluate() over the auto candidates "
                   "(without methods: the default set, kernel, kernel:24, delaunay@display, "
                   "knn:4@display; flow when the package has its fields; depth-shadows when it "
                   "has a depth map; neural with a model); "
                   "the report's 'auto' names the cheapest method within the tolerance of the "
                   "best, and why. save: record it in the package's manifest (Relighter and "
                   "vlight render then use it when no method is given; a Package opened before "
                   "still shows its old manifest).\n\n") +
       kEvalArgs)
          .c_str());

  m.def(
      "compare",
      [](const py::object& predicted, const py::object& reference) {
        const Image p = image_argument(predicted, "predicted");
        const Image r = image_argument(reference, "reference");
        Expected<eval::Quality> q = Error{};
        {
          py::gil_scoped_release nogil;
          q = eval::compare(p, r);
        }
        if (!q) raise_value("reference", q.message());
        py::dict d;
        d["psnr_srgb8_db"] = q->psnr_srgb8_db;
        d["psnr_linear_db"] = q->psnr_linear_db;
        d["ssim"] = q->ssim;
        return d;
      },
      py::arg("predicted"), py::arg("reference"),
      "The evaluation's metrics of a prediction against a reference (scene-linear images of one "
      "size): psnr_srgb8_db (8-bit sRGB, peak 255), psnr_linear_db (peak 1) and ssim (of "
      "8-bit sRGB luminance), exactly as vlight eval computes them.");

  m.def(
      "methods",
      [] {
        py::list out;
        for (const MethodEntry* e : method_registry()) {
          py::dict d;
          MethodSpec spec;
          spec.entry = e;
          spec.parameter = e->default_parameter;
          d["name"] = spec.name();
          d["entry"] = std::string(e->name);
          d["parameter"] = e->parameter.empty() ? py::object(py::none())
                                                : py::object(py::str(std::string(e->parameter)));
          d["description"] = std::string(e->description);
          const MethodTraits& t = e->traits;
          d["planar"] = t.planar;
          d["directional"] = t.directional;
          d["fitted"] = t.fitted;
          d["trained"] = t.trained;
          d["exact_at_samples"] = t.exact_at_samples;
          d["in_default_set"] = e->in_default_set;
          out.append(d);
        }
        return out;
      },
      "The method registry, in the help's order: dicts of name (the stable name with the "
      "default parameter), entry, parameter (its letter, or None), description and traits.");
}

}  // namespace vlight::python
