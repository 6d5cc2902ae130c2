// vlight eval PKG [--methods LIST] [--truth PKG | --truth-scene SCENE|sample [--queries CSV]]
//                 [--sets LIST] [--json] [--chart CHART.png] [--report REPORT.md] [--auto]
// Default protocol: leave-one-out on the package.
#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <sstream>

#include "cli_common.h"
#include "vlight/capture/scene.h"
#include "vlight/eval/chart.h"
#include "vlight/eval/evaluate.h"
#include "vlight/lightfield/file_io.h"
#include "vlight/lightfield/interpolants.h"
#include "vlight/lightfield/pose_path.h"

namespace vlight::cli {
namespace fs = std::filesystem;

namespace {
// kernel and kernel:K in one space are one series on the chart (the front over K).
std::string chart_series(const std::string& method) {
  auto spec = lightfield::parse_method(method);
  if (!spec || spec->entry->name != "kernel") return {};
  return "kernel@" +
         std::string(lightfield::to_string(spec->space.value_or(spec->traits().default_space)));
}
}  // namespace

void add_eval(CLI::App& root, std::vector<Subcommand>* out) {
  struct Options {
    std::string package, truth, truth_scene, queries, chart, report, space, model;
    std::vector<std::string> methods, sets = {"midpoints", "off_plane", "path"};
    int max_queries = 32, runs = 7;
    double tolerance = 0.25, budget_ms = 0, cache_mb = -1;
    bool automatic = false, save = false;
    ReportOptions out;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* app = root.add_subcommand(
      "eval",
      "Compare relighting methods on a dataset: accuracy against speed, and where each breaks");
  app->add_option("package", opt->package, "Package directory (NAME.vlight)")->required();
  app->add_option("--methods", opt->methods,
                  "Comma-separated methods (default: all of these that the package can have):\n" +
                      lightfield::methods_help())
      ->delimiter(',');
  auto* truth =
      app->add_option("--truth", opt->truth, "Ground-truth package: its lights are the queries");
  auto* scene =
      app->add_option("--truth-scene", opt->truth_scene,
                      "Ground truth rendered from a scene (JSON, or 'sample' for the embedded one)")
          ->excludes(truth);
  auto* queries = app->add_option("--queries", opt->queries,
                                  "With --truth-scene: pose CSV of the virtual lights")
                      ->needs(scene);
  app->add_option("--sets", opt->sets,
                  "With --truth-scene: built-in query sets (midpoints,random,off_plane,path)")
      ->delimiter(',')
      ->capture_default_str()
      ->needs(scene)
      ->excludes(queries);
  app->add_option("--max-queries", opt->max_queries, "Queries per set (leave-one-out: lights)")
      ->check(CLI::Range(1, 100000))
      ->capture_default_str();
  app->add_option("--runs", opt->runs, "Timed frames per method (after 2 warm-up frames)")
      ->check(CLI::Range(1, 1000))
      ->capture_default_str();
  add_space_option(app, &opt->space);
  add_cache_option(app, &opt->cache_mb);
  app->add_option("--model", opt->model,
                  "neural, neural-student: the trained model file (vlight export PKG --model "
                  "M.exr --method neural); with --auto, both join the candidates");
  app->add_option("--tolerance", opt->tolerance, "--auto: accuracy tolerance, dB")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 99.0))
      ->capture_default_str();
  auto* automatic = app->add_flag(
      "--auto", opt->automatic,
      "Name the cheapest method within the tolerance of the best, and why (without --methods: "
      "the default set, kernel, kernel:24, delaunay@display and knn:4@display; flow when the "
      "package has its fields, vlight prepare --flow; depth-shadows when it has a depth map)");
  app->add_option("--budget-ms", opt->budget_ms,
                  "--auto: choose only among methods within this many ms per frame (at the "
                  "package's resolution, here)")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1e6))
      ->needs(automatic);
  app->add_flag("--save", opt->save,
                "--auto: record the choice, its parameters and figures in the package's "
                "manifest (render and view then use it when --method is not given)")
      ->needs(automatic);
  app->add_option("--chart", opt->chart, "Write the accuracy-against-speed chart (PNG)")
      ->check(outside_packages());
  app->add_option("--report", opt->report,
                  "Write the Markdown report (table, chart, stability cases)")
      ->check(outside_packages());
  opt->out.add(app, "Print the report (every number) as JSON on stdout, instead of the table");
  out->push_back(
      {app, [opt]() {
         eval::EvalOptions o;
         if (!opt->methods.empty()) o.methods = opt->methods;
         o.max_queries = opt->max_queries;
         o.timing_runs = opt->runs;
         o.auto_tolerance_db = opt->tolerance;
         o.budget_ms = opt->budget_ms;
         o.progress = !opt->out.quiet;
         o.space = parse_space_option(opt->space);
         o.model_file = opt->model;
         o.sets.clear();
         for (const auto& s : opt->sets) {
           auto q = eval::parse_query_set(s);
           if (!q) throw UsageError{"--sets: " + q.message()};
           o.sets.push_back(*q);
         }
         for (const auto& m : o.methods)
           if (auto s = lightfield::parse_method(m); !s)
             throw UsageError{"--methods: " + s.message()};
         for (const std::string* f : {&opt->chart})
           if (!f->empty() && fs::path(*f).extension() != ".png")
             throw UsageError{"--chart: '" + *f + "' must end in .png"};

         auto pkg = lightfield::Package::open(opt->package);
         if (!pkg) return fail(pkg.error());
         pkg->set_cache_budget(cache_budget_bytes(opt->cache_mb));
         if (opt->automatic && opt->methods.empty())
           o.methods = eval::auto_candidates(*pkg, o.model_file);
         if (!opt->truth.empty()) {
           o.protocol = eval::Protocol::kTruthPackage;
           o.truth_package = opt->truth;
         } else if (!opt->truth_scene.empty()) {
           o.protocol = eval::Protocol::kTruthScene;
           if (opt->truth_scene == "sample") {
             o.truth_scene =
                 capture::sample_scene(pkg->manifest().camera.width, pkg->manifest().camera.height);
           } else {
             auto scene = capture::load_scene(opt->truth_scene);
             if (!scene) return fail(scene.error());
             o.truth_scene = std::move(*scene);
           }
           if (!opt->queries.empty()) {
             auto poses = lightfield::read_pose_path(opt->queries, std::nullopt);
             if (!poses) return fail(poses.error());
             o.custom_queries = *poses;
           }
         }
         auto report = eval::evaluate(*pkg, o);
         if (!report) return fail(report.error());
         if (!opt->chart.empty()) {
           std::vector<eval::ChartPoint> points;
           for (const auto& m : report->methods)
             if (m.error.empty())
               points.push_back({m.method, m.ms_per_frame, m.mean.psnr_srgb8_db, m.pareto,
                                 chart_series(m.method)});
           eval::ChartOptions co;
           co.title = fs::path(report->package).filename().string() + ": " +
                      eval::to_string(report->protocol);
           if (Status s = eval::write_chart(opt->chart, points, co); !s) return fail(s.error());
         }
         if (!opt->report.empty()) {
           std::string chart_rel;
           if (!opt->chart.empty())
             chart_rel = fs::absolute(opt->chart)
                             .lexically_relative(fs::absolute(opt->report).parent_path())
                             .string();
           if (Status s = lightfield::write_file_atomic(opt->report,
                                                        eval::report_markdown(*report, chart_rel));
               !s)
             return fail(s.error());
         }
         if (opt->save) {
           auto rec = eval::recommendation(*report);
           if (!rec) return fail(rec.error());
           if (Status s = lightfield::save_recommendation(opt->package, *rec); !s)
             return fail(s.error());
           if (!opt->out.quiet)
             std::fprintf(stderr, "vlight: saved the recommendation %s in %s\n",
                          rec->method.c_str(), (fs::path(opt->package) / "manifest.json").c_str());
         }
         if (opt->out.json) {
           std::printf("%s\n", eval::report_json(*report).c_str());
           return kExitOk;
         }
         // The table on stdout.
         // The method column as wide as its longest name ("kernel:24@display").
         int w = 10;
         for (const auto& m : report->methods) w = std::max(w, int(m.method.size()));
         std::printf("%-*s %9s %9s %7s %9s %7s %10s\n", w, "method", "sRGB8 dB", "linear dB",
                     "SSIM", "worst dB", "ghost %", "ms/frame");
         for (const auto& m : report->methods) {
           if (!m.error.empty()) {
             std::printf("%-*s not available: %s\n", w, m.method.c_str(), m.error.c_str());
             continue;
           }
           char ghost[16] = "-";
           if (m.ghost) std::snprintf(ghost, sizeof ghost, "%.2f", 100 * *m.ghost);
           std::printf("%-*s %9.2f %9.2f %7.4f %9.2f %7s %10.4f%s\n", w, m.method.c_str(),
                       m.mean.psnr_srgb8_db, m.mean.psnr_linear_db, m.mean.ssim,
                       m.worst_psnr_srgb8_db, ghost, m.ms_per_frame, m.pareto ? "  pareto" : "");
         }
         if (opt->automatic)
           std::printf("auto: %s: %s\n", report->auto_method.c_str(), report->auto_reason.c_str());
         return kExitOk;
       }});
}

}  // namespace vlight::cli
