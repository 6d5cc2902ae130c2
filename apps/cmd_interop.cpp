// vlight export PKG|MODEL [--lp OUT.lp] [--ptm OUT.ptm] [--hsh OUT.rti] [--model OUT.exr]
// vlight import FOLDER [--lp DIRS.lp] -o PKG   (an RTI capture: photographs + .lp)
// vlight import FILE.ptm|FILE.rti -o MODEL.exr (an RTI model as vlight's model file)
#include <spawn.h>
#include <sys/wait.h>

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <optional>

#include "cli_common.h"
#include "vlight/capture/ingest.h"
#include "vlight/interop/lp.h"
#include "vlight/interop/rti_formats.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/reflectance_model.h"
#include "vlight/lightfield/relighter.h"

extern char** environ;

namespace vlight::cli {
namespace fs = std::filesystem;

namespace {

Status export_lp(const lightfield::Package& pkg, const std::string& lp, size_t* count) {
  const auto& m = pkg.manifest();
  std::vector<interop::LpEntry> entries;
  for (const auto& l : m.lights) {
    // Planar packages: the direction from the object centre to the light.
    glm::dvec3 d = m.domain.kind == lightfield::DomainKind::kDirectional
                       ? l.direction
                       : l.position - m.domain.object_center;
    if (!(glm::length(d) > 0))
      return Error{pkg.path().string() + ": a light stands at the object centre"};
    // Image paths relative to the .lp's folder, as RTI tools expect.
    fs::path image = fs::absolute(pkg.path() / l.file);
    fs::path rel = image.lexically_relative(fs::absolute(fs::path(lp)).parent_path());
    entries.push_back(
        {rel.empty() ? image.string() : rel.string(), interop::rig_to_rti(glm::normalize(d)), 0});
  }
  *count = entries.size();
  return interop::write_lp(lp, entries);
}

// The neural trainer (apps/neural_train, the one program linking libtorch): $VLIGHT_NEURAL_TRAINER,
// else vlight-neural-train beside this program.
fs::path neural_trainer() {
  if (const char* env = std::getenv("VLIGHT_NEURAL_TRAINER"); env && *env) return env;
  std::error_code ec;
  const fs::path self = fs::read_symlink("/proc/self/exe", ec);
  return (ec ? fs::path("vlight-neural-train") : self.parent_path() / "vlight-neural-train");
}

// A double as text that reads back as the same value (std::to_string keeps 6 decimals).
std::string exact(double v) {
  char b[32];
  std::snprintf(b, sizeof(b), "%.17g", v);
  return b;
}

// Runs the trainer with `args`, its output passed through; its exit status.
int run_neural_trainer(const std::vector<std::string>& args) {
  const fs::path trainer = neural_trainer();
  std::error_code ec;
  if (!fs::exists(trainer, ec))
    return fail(trainer.string() +
                ": the neural trainer is not built (it needs libtorch: apt install libtorch-dev, "
                "then rebuild)");
  std::vector<char*> argv{const_cast<char*>(trainer.c_str())};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  pid_t pid = 0;
  if (const int e = ::posix_spawn(&pid, trainer.c_str(), nullptr, nullptr, argv.data(), environ);
      e != 0)
    return fail(trainer.string() + ": cannot be started: " + std::strerror(e));
  int status = 0;
  pid_t waited;
  while ((waited = ::waitpid(pid, &status, 0)) < 0 && errno == EINTR) {
  }
  if (waited < 0) return fail(trainer.string() + ": lost: " + std::strerror(errno));
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

}  // namespace

void add_export(CLI::App& root, std::vector<Subcommand>* out) {
  struct Options {
    std::string input, lp, ptm, hsh, model, ptm_format = "lrgb", method, space;
    int order = 3;
    ReportOptions report;
    bool order_given = false;
    // neural (vlight-neural-train's options)
    int epochs = 30, samples = 20000, student_hidden = 32;
    unsigned seed = 1;
    double time_budget = 0;
    bool resume = false;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* app = root.add_subcommand(
      "export",
      "Export for other tools: lights as RTI .lp; fitted models as .ptm, .rti or model EXR");
  app->add_option("input", opt->input,
                  "Package directory (NAME.vlight), or a model file to convert")
      ->required();
  app->add_option("--lp", opt->lp,
                  "Write the lights as an RTI .lp file (directions, RTI convention)")
      ->check(outside_packages());
  auto* ptm =
      app->add_option("--ptm", opt->ptm, "Fit a PTM (display-referred) and write it as PTM_1.2")
          ->check(outside_packages());
  app->add_option("--ptm-format", opt->ptm_format, "lrgb (one polynomial, per-pixel colour) or rgb")
      ->capture_default_str()
      ->check(CLI::IsMember({"lrgb", "rgb"}))
      ->needs(ptm);
  auto* hsh = app->add_option("--hsh", opt->hsh,
                              "Fit hemispherical harmonics (display-referred), write #HSH1.2 .rti")
                  ->check(outside_packages());
  app->add_option("--order", opt->order, "HSH order N for --hsh: 2, 3 or 4 (N*N terms)")
      ->check(CLI::Range(2, 4))
      ->capture_default_str()
      ->needs(hsh)
      ->each([opt](const std::string&) { opt->order_given = true; });
  auto* model =
      app->add_option("--model", opt->model, "Write vlight's lossless model EXR of --method")
          ->check(outside_packages());
  app->add_option("--method", opt->method,
                  "Model for --model: ptm, hsh:N, kernel:K (K light-space planes; optionally "
                  "@display or @linear) or neural (trained by vlight-neural-train, libtorch)")
      ->needs(model);
  app->add_option("--space,--fit-space", opt->space,
                  "Working space for --model: linear or display (default: the method's own, "
                  "README \"Working space\")")
      ->needs(model);
  auto* epochs = app->add_option("--epochs", opt->epochs, "neural: training epochs")
                     ->check(CLI::Range(1, 100000))
                     ->capture_default_str()
                     ->needs(model);
  auto* samples = app->add_option("--samples", opt->samples, "neural: pixels trained on per epoch")
                      ->check(CLI::Range(16, 1 << 26))
                      ->capture_default_str()
                      ->needs(model);
  auto* seed = app->add_option("--seed", opt->seed, "neural: random seed")
                   ->capture_default_str()
                   ->needs(model);
  auto* budget = app->add_option("--time-budget", opt->time_budget,
                                 "neural: start no epoch after this many seconds (0: none)")
                     ->check(CLI::Range(0.0, 1e7))
                     ->needs(model);
  auto* student =
      app->add_option("--student-hidden", opt->student_hidden,
                      "neural: width of the distilled student's hidden layers (0: none)")
          ->check(CLI::Range(0, 256))
          ->capture_default_str()
          ->needs(model);
  auto* resume = app->add_flag("--resume", opt->resume,
                               "neural: continue a stopped training from MODEL.checkpoint")
                     ->needs(model);
  opt->report.add(app);
  out->push_back(
      {app, [opt, epochs, samples, seed, budget, student, resume]() {
         using namespace lightfield;
         if (opt->lp.empty() && opt->ptm.empty() && opt->hsh.empty() && opt->model.empty())
           throw UsageError{"name at least one of --lp, --ptm, --hsh, --model"};
         const bool neural = opt->method == "neural" || opt->method.rfind("neural@", 0) == 0;
         if (neural && opt->method != "neural" && opt->method != "neural@display")
           throw UsageError{"--method neural: trained on display values only"};
         if (!neural && (epochs->count() || samples->count() || seed->count() || budget->count() ||
                         student->count() || resume->count()))
           throw UsageError{
               "--epochs, --samples, --seed, --time-budget, --student-hidden, --resume go with "
               "--method neural"};
         if (neural) {  // trained by the trainer program, which writes the model file itself
           std::error_code ec;
           if (!fs::is_directory(opt->input, ec))
             throw UsageError{"--method neural: trains on a package (a directory)"};
           if (!opt->lp.empty() || !opt->ptm.empty() || !opt->hsh.empty() || !opt->space.empty())
             throw UsageError{"--method neural: only --model (display space; no .ptm or .rti)"};
           const std::string ext = fs::path(opt->model).extension().string();
           if (ext != ".exr" && ext != ".EXR")
             throw UsageError{"--model: '" + opt->model + "' must end in .exr"};
           std::vector<std::string> args = {opt->input,
                                            "-o",
                                            opt->model,
                                            "--epochs",
                                            std::to_string(opt->epochs),
                                            "--samples",
                                            std::to_string(opt->samples),
                                            "--seed",
                                            std::to_string(opt->seed),
                                            "--time-budget",
                                            exact(opt->time_budget),
                                            "--student-hidden",
                                            std::to_string(opt->student_hidden)};
           if (opt->resume) args.push_back("--resume");
           if (opt->report.json) args.push_back("--json");
           if (opt->report.quiet) args.push_back("-q");
           return run_neural_trainer(args);
         }
         {
           std::error_code fec;
           if (opt->order_given && fs::is_regular_file(opt->input, fec))
             throw UsageError{"--order: a model file keeps its own order"};
         }
         const interop::PtmFormat ptm_format =
             opt->ptm_format == "rgb" ? interop::PtmFormat::kRgb : interop::PtmFormat::kLrgb;
         const std::optional<FitSpace> space = parse_space_option(opt->space);
         std::optional<ModelSpec> model_spec;     // converting a model file: what it must be
         std::optional<MethodSpec> model_method;  // from a package: the method to build
         if (!opt->model.empty()) {
           std::error_code ec;
           const bool from_file = fs::is_regular_file(opt->input, ec);
           if (opt->method.empty() && !from_file)
             throw UsageError{"--model needs --method ptm, hsh:N, kernel:K or neural"};
           if (!opt->method.empty() && from_file) {
             auto ms = parse_model_spec(opt->method);
             if (!ms) throw UsageError{"--method: " + ms.message()};
             model_spec = *ms;
           } else if (!opt->method.empty()) {
             auto ms = parse_method(opt->method);
             if (!ms) throw UsageError{"--method: " + ms.message()};
             if (!ms->entry->make_model)
               throw UsageError{"--method: " + ms->name() +
                                " has no model file (ptm, hsh:N, kernel:K and neural have)"};
             model_method = *ms;
           }
           if (from_file && space) throw UsageError{"--space: a model file keeps its own space"};
           const std::string ext = fs::path(opt->model).extension().string();
           if (ext != ".exr" && ext != ".EXR")
             throw UsageError{"--model: '" + opt->model + "' must end in .exr"};
         }
         nlohmann::json report = {{"input", opt->input}};
         std::string model_line;  // what was built, for the "wrote" line

         std::error_code ec;
         if (fs::is_regular_file(opt->input, ec)) {
           // A model file: convert it.
           if (!opt->lp.empty()) throw UsageError{"--lp: a model file has no lights"};
           auto m = interop::read_any_model(opt->input);
           if (!m) return fail(m.error());
           if (model_spec && model_spec->name() != m->spec.name())
             return fail(opt->input + ": is a " + m->spec.name() + " model, not " +
                         model_spec->name());
           if (!opt->ptm.empty()) {
             if (Status s = interop::write_ptm(opt->ptm, *m, ptm_format); !s)
               return fail(s.error());
             report["ptm"] = opt->ptm;
           }
           if (!opt->hsh.empty()) {
             if (Status s = interop::write_hsh(opt->hsh, *m); !s) return fail(s.error());
             report["hsh"] = opt->hsh;
           }
           if (!opt->model.empty()) {
             if (Status s = write_model_exr(opt->model, *m); !s) return fail(s.error());
             report["model"] = opt->model;
           }
         } else {
           auto pkg = Package::open(opt->input);
           if (!pkg) return fail(pkg.error());
           if (!opt->lp.empty()) {
             size_t count = 0;
             if (Status s = export_lp(*pkg, opt->lp, &count); !s) return fail(s.error());
             report["lp"] = opt->lp;
             report["lights"] = count;
           }
           auto fit = [&](ModelSpec spec, FitSpace fs_) -> Expected<FittedModel> {
             FitOptions fo;
             fo.spec = spec;
             fo.space = fs_;
             fo.progress = !opt->report.quiet;
             return fit_model(*pkg, fo);
           };
           if (!opt->ptm.empty()) {
             ModelSpec spec;
             spec.basis = ModelSpec::Basis::kPtm;
             auto m = fit(spec, FitSpace::kDisplay);  // RTI files hold display-referred values
             if (!m) return fail(m.error());
             if (Status s = interop::write_ptm(opt->ptm, *m, ptm_format); !s)
               return fail(s.error());
             report["ptm"] = opt->ptm;
           }
           if (!opt->hsh.empty()) {
             ModelSpec spec;
             spec.order = opt->order;
             auto m = fit(spec, FitSpace::kDisplay);
             if (!m) return fail(m.error());
             if (Status s = interop::write_hsh(opt->hsh, *m); !s) return fail(s.error());
             report["hsh"] = opt->hsh;
           }
           if (!opt->model.empty()) {
             RelightOptions ro;
             ro.method = *model_method;
             ro.space = space;
             ro.progress = !opt->report.quiet;
             const auto t0 = std::chrono::steady_clock::now();
             auto m = build_model(*pkg, ro);
             if (!m) return fail(m.error());
             const double seconds =
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
             if (Status s = write_model_exr(opt->model, *m); !s) return fail(s.error());
             report["model"] = opt->model;
             report["method"] = m->spec.name();
             report["fit_space"] = to_string(m->space);
             report["build_seconds"] = seconds;
             report["bytes"] = m->bytes();
             report["terms"] = m->spec.terms();
             if (m->spec.basis == ModelSpec::Basis::kKernel) {
               report["kernel_width"] = m->kernel.width;
               report["kernel_lambda"] = m->kernel.lambda;
             }
             char line[200];
             std::snprintf(line, sizeof(line),
                           "%s, %s, %d planes of %dx%d, %.1f MB, built in %.2f s",
                           m->spec.name().c_str(), to_string(m->space), m->spec.terms(), m->width,
                           m->height, double(m->bytes()) / 1e6, seconds);
             model_line = line;
           }
         }
         if (opt->report.json) {
           print_json(report);
         } else {
           for (const char* key : {"lp", "ptm", "hsh", "model"})
             if (report.contains(key))
               std::printf("wrote %s%s\n", report[key].get<std::string>().c_str(),
                           key == std::string("model") && !model_line.empty()
                               ? (" (" + model_line + ")").c_str()
                               : "");
         }
         return kExitOk;
       }});
}

void add_import(CLI::App& root, std::vector<Subcommand>* out) {
  struct Options {
    std::string folder, lp, output;
    ReportOptions report;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* app = root.add_subcommand(
      "import",
      "Import an RTI capture (photographs + .lp) as a package, or a .ptm / .rti model "
      "as a vlight model EXR");
  app->add_option("input", opt->folder, "Folder of the photographs, or a .ptm / .rti file")
      ->required();
  app->add_option("--lp", opt->lp,
                  "The capture's .lp file (default: FOLDER/*.lp when there is one)");
  app->add_option("-o,--output", opt->output, "PKG.vlight (a capture) or MODEL.exr (a model)")
      ->check(outside_packages())
      ->required();
  opt->report.add(app);
  out->push_back(
      {app, [opt]() {
         std::error_code fec;
         if (fs::is_regular_file(opt->folder, fec)) {
           const std::string ext = fs::path(opt->output).extension().string();
           if (ext != ".exr" && ext != ".EXR")
             throw UsageError{"-o: a model is imported as a model EXR: '" + opt->output +
                              "' must end in .exr"};
           if (!opt->lp.empty()) throw UsageError{"--lp goes with a folder of photographs"};
           auto m = interop::read_rti_model(opt->folder);
           if (!m) return fail(m.error());
           if (Status s = lightfield::write_model_exr(opt->output, *m); !s) return fail(s.error());
           if (opt->report.json)
             print_json({{"model", opt->output},
                         {"method", m->spec.name()},
                         {"width", m->width},
                         {"height", m->height},
                         {"fit_space", lightfield::to_string(m->space)}});
           else
             std::printf("wrote %s: %s model, %dx%d\n", opt->output.c_str(), m->spec.name().c_str(),
                         m->width, m->height);
           return kExitOk;
         }
         capture::IngestOptions o;
         o.folder = opt->folder;
         o.progress = !opt->report.quiet;
         if (!opt->lp.empty()) {
           o.lp = opt->lp;
         } else {
           std::error_code ec;
           for (const auto& e : fs::directory_iterator(opt->folder, ec))
             if (e.path().extension() == ".lp") {
               if (!o.lp.empty())
                 throw UsageError{opt->folder + ": several .lp files; name one with --lp"};
               o.lp = e.path();
             }
           if (o.lp.empty()) return fail(opt->folder + ": no .lp file (name one with --lp)");
         }
         InterruptGuard guard;  // Ctrl-C stops after the photographs in hand: resumable
         bool stopped = false;  // the ingest stopped for the signal (not failed for another reason)
         o.on_image = [&stopped](int, int) { return !(stopped = stopped || interrupted()); };
         auto r = capture::ingest(o, opt->output);
         if (!r && stopped) {
           std::fprintf(stderr, "vlight: %s\n", r.message().c_str());
           return 128 + interrupting_signal();  // 130 for Ctrl-C, as a shell reports it
         }
         if (!r) return fail(r.error());
         for (const auto& w : r->warnings) std::fprintf(stderr, "vlight: warning: %s\n", w.c_str());
         if (opt->report.json)
           print_json({{"package", opt->output}, {"images", r->images}, {"lp", o.lp.string()}});
         else
           std::printf("wrote %s: %d images from %s\n", opt->output.c_str(), r->images,
                       o.lp.string().c_str());
         return kExitOk;
       }});
}

}  // namespace vlight::cli
