// vlight check PKG, vlight info PKG.
#include <cstdio>
#include <filesystem>
#include <memory>
#include <mutex>

#include "cli_common.h"
#include "vlight/interop/rti_formats.h"
#include "vlight/lightfield/light_flow.h"
#include "vlight/lightfield/methods.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/reflectance_model.h"

namespace vlight::cli {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

void add_check(CLI::App& root, std::vector<Subcommand>* out) {
  struct Options {
    std::string package;
    ReportOptions report;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* app = root.add_subcommand(
      "check", "Verify a package: schema, every file's size and SHA-256, dimensions, pixels");
  app->add_option("package", opt->package, "Package directory (NAME.vlight)")->required();
  opt->report.add(app, "Print {\"ok\", \"problems\": [{file, field, what}]} on stdout", false);
  out->push_back(
      {app, [opt]() {
         auto problems = check_package(opt->package);
         if (opt->report.json) {
           nlohmann::json j;
           j["ok"] = problems.empty();
           j["package"] = opt->package;
           j["problems"] = nlohmann::json::array();
           for (const auto& p : problems)
             j["problems"].push_back({{"file", p.file}, {"field", p.field}, {"what", p.what}});
           print_json(j);
         } else {
           for (const auto& p : problems) {
             Problem q = p;
             if (q.file != opt->package) q.file = (fs::path(opt->package) / q.file).string();
             fail(q.to_string());
           }
           if (problems.empty()) std::printf("%s: ok\n", opt->package.c_str());
         }
         return problems.empty() ? kExitOk : kExitFailed;
       }});
}

void add_prepare(CLI::App& root, std::vector<Subcommand>* out) {
  struct Options {
    std::string package;
    bool flow = false;
    int neighbours = 6;
    ReportOptions report;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* app = root.add_subcommand(
      "prepare",
      "Add derived data to a package: --flow, the light-space flow fields of the flow "
      "method (checked by vlight check like every image)");
  app->add_option("package", opt->package, "Package directory (NAME.vlight)")->required();
  app->add_flag("--flow", opt->flow,
                "Estimate the flow fields between neighbouring lights (replacing any it has)");
  app->add_option("--neighbours", opt->neighbours,
                  "--flow: besides the triangulation's edges, each light's this many nearest "
                  "(the layouts leave-one-out makes find theirs)")
      ->check(CLI::Range(0, 32))
      ->capture_default_str();
  opt->report.add(app);
  out->push_back({app, [opt]() {
                    if (!opt->flow) throw UsageError{"prepare: say what to add (--flow)"};
                    // Called from the workers: one line, counting up, ended once.
                    auto mutex = std::make_shared<std::mutex>();
                    auto shown = std::make_shared<size_t>(0);
                    auto progress = [opt, mutex, shown](size_t done, size_t total) {
                      if (opt->report.quiet) return;
                      std::lock_guard<std::mutex> lock(*mutex);
                      if (done <= *shown || (done % 16 != 0 && done != total)) return;
                      *shown = done;
                      std::fprintf(stderr, "\rflow: %zu/%zu fields", done, total);
                      if (done == total) std::fprintf(stderr, "\n");
                    };
                    auto r = prepare_package_flow(opt->package, opt->neighbours, progress);
                    if (!r) return fail(r.error());
                    if (opt->report.json) {
                      print_json({{"package", opt->package},
                                  {"flow_fields", r->fields},
                                  {"scale", r->scale},
                                  {"width", r->width},
                                  {"height", r->height},
                                  {"reliable", r->reliable},
                                  {"seconds", r->seconds}});
                    } else {
                      std::printf(
                          "%s: %zu flow fields of %dx%d (1/%d scale), %.0f %% reliable, %.1f s\n",
                          opt->package.c_str(), r->fields, r->width, r->height, r->scale,
                          100 * r->reliable, r->seconds);
                    }
                    return kExitOk;
                  }});
}

void add_info(CLI::App& root, std::vector<Subcommand>* out) {
  struct Options {
    std::string package;
    ReportOptions report;
  };
  auto opt = std::make_shared<Options>();
  CLI::App* app = root.add_subcommand(
      "info", "Describe a package (lights, image size, domain, camera) or a model file");
  app->add_option("package", opt->package,
                  "Package directory (NAME.vlight), or a .ptm / .rti / model EXR")
      ->required();
  opt->report.add(app, "Print the description as JSON on stdout", false);
  out->push_back(
      {app, [opt]() {
         std::error_code ec;
         if (std::filesystem::is_regular_file(opt->package, ec)) {
           auto model = interop::read_any_model(opt->package);
           if (!model) return fail(model.error());
           nlohmann::json j = {
               {"model", opt->package},        {"method", model->spec.name()},
               {"terms", model->spec.terms()}, {"width", model->width},
               {"height", model->height},      {"fit_space", to_string(model->space)},
               {"bytes", model->bytes()}};
           const bool kernel = model->spec.basis == ModelSpec::Basis::kKernel;
           if (kernel) {
             j["kernel_lights"] = model->kernel.directions.size();
             j["kernel_width"] = model->kernel.width;
             j["kernel_lambda"] = model->kernel.lambda;
           }
           const bool neural = model->spec.basis == ModelSpec::Basis::kNeural;
           // neural: the decoders' widths, "25-50-50-50-3"
           auto widths = [](const std::vector<NeuralLayer>& d) {
             std::string s = d.empty() ? "" : std::to_string(d.front().in);
             for (const NeuralLayer& l : d) s += "-" + std::to_string(l.out);
             return s;
           };
           std::string layers, student;
           if (neural) {
             const NeuralNet& n = model->neural;
             layers = widths(n.decoder);
             student = widths(n.student);
             j.erase("terms");
             j["code_size"] = n.code_size;
             j["light_input"] = n.light_input == NeuralLightInput::kCubic ? "cubic" : "uv";
             j["decoder"] = layers;
             j["student"] = student.empty() ? nlohmann::json(nullptr) : nlohmann::json(student);
             if (!student.empty())
               j["student_heldout_psnr_db"] = n.training.student_heldout_psnr_db;
             j["epochs"] = n.training.epochs;
             j["samples"] = n.training.samples;
             j["seed"] = n.training.seed;
             j["train_seconds"] = n.training.seconds;
             j["heldout_psnr_db"] = n.training.heldout_psnr_db;
           }
           if (opt->report.json) {
             print_json(j);
             return kExitOk;
           }
           const std::string what =
               neural ? std::to_string(model->neural.code_size) + " 8-bit codes per pixel"
                      : std::to_string(model->spec.terms()) + " terms per channel";
           std::printf("%s\n  model    %s (%s)\n  size     %dx%d, %.1f MB\n  fitted   %s values\n",
                       opt->package.c_str(), model->spec.name().c_str(), what.c_str(), model->width,
                       model->height, double(model->bytes()) / 1e6, to_string(model->space));
           if (neural) {
             const NeuralTraining& t = model->neural.training;
             std::printf(
                 "  decoder  %s (ELU; light terms: %s)\n  trained  %d epochs of %d pixels, seed "
                 "%u, %.1f s; held-out pixels %.2f dB\n",
                 layers.c_str(),
                 model->neural.light_input == NeuralLightInput::kCubic ? "cubic" : "uv", t.epochs,
                 t.samples, t.seed, t.seconds, t.heldout_psnr_db);
             if (!student.empty())
               std::printf("  student  %s (neural-student), held-out pixels %.2f dB\n",
                           student.c_str(), t.student_heldout_psnr_db);
           }
           if (kernel)
             std::printf("  kernel   %zu light directions, width %.4g, lambda %.3g\n",
                         model->kernel.directions.size(), model->kernel.width,
                         model->kernel.lambda);
           return kExitOk;
         }
         auto pkg = Package::open(opt->package);
         if (!pkg) return fail(pkg.error());
         const Manifest& m = pkg->manifest();
         const bool planar = m.domain.kind == DomainKind::kPlanar;
         glm::dvec3 lo(INFINITY), hi(-INFINITY);
         uint64_t bytes = 0;
         for (const auto& s : m.lights) {
           const glm::dvec3 c = planar ? s.position : s.direction;
           lo = glm::min(lo, c);
           hi = glm::max(hi, c);
           bytes += s.bytes;
         }
         nlohmann::json j;
         j["package"] = opt->package;
         j["version"] = m.version;
         j["lights"] = m.lights.size();
         j["width"] = m.camera.width;
         j["height"] = m.camera.height;
         j["domain"] = to_string(m.domain.kind);
         j["object_center"] = to_json(m.domain.object_center);
         j["camera"] = {
             {"fx", m.camera.fx}, {"fy", m.camera.fy}, {"cx", m.camera.cx}, {"cy", m.camera.cy}};
         j[planar ? "position_min" : "direction_min"] = to_json(lo);
         j[planar ? "position_max" : "direction_max"] = to_json(hi);
         j["ambient"] = m.ambient ? m.ambient->file : "mean of the images";
         j["depth"] = m.depth ? nlohmann::json(m.depth->file) : nlohmann::json(nullptr);
         uint64_t flow_bytes = 0;
         if (m.flow) {
           for (const FlowEdge& e : m.flow->edges) flow_bytes += e.entry.bytes;
           j["flow"] = {{"fields", m.flow->edges.size()},
                        {"width", m.flow->width},
                        {"height", m.flow->height},
                        {"scale", m.flow->scale},
                        {"bytes", flow_bytes},
                        {"created", m.flow->created}};
         } else {
           j["flow"] = nullptr;
         }
         j["image_bytes"] = bytes;
         // In memory a light image is its pixels (half RGB); render, view and eval keep at most
         // --cache-mb of them.
         const uint64_t pixels_bytes = uint64_t(m.camera.width) * m.camera.height * 6;
         const uint64_t budget = default_cache_budget();
         j["memory"] = {{"image_bytes", pixels_bytes},
                        {"all_images_bytes", pixels_bytes * m.lights.size()},
                        {"cache_budget_bytes", budget}};
         j["color"] = {{"space", m.color_space}, {"encoding", m.color_encoding}};
         j["capture"] = {{"plan", m.capture_plan},
                         {"device", m.capture_device},
                         {"created", m.capture_created}};
         const auto& rec = m.recommendation;
         if (rec)
           j["recommendation"] = {{"method", rec->method},
                                  {"kernel_width", rec->kernel_width},
                                  {"kernel_lambda", rec->kernel_lambda},
                                  {"model", rec->model},
                                  {"psnr_srgb8_db", rec->psnr_srgb8_db},
                                  {"psnr_linear_db", rec->psnr_linear_db},
                                  {"ms_per_frame", rec->ms_per_frame},
                                  {"protocol", rec->protocol},
                                  {"queries", rec->queries},
                                  {"budget_ms", rec->budget_ms},
                                  {"reason", rec->reason},
                                  {"created", rec->created}};
         if (opt->report.json) {
           print_json(j);
         } else {
           std::printf("%s\n  lights   %zu (%s)\n  images   %dx%d RGB half, %.1f MB\n",
                       opt->package.c_str(), m.lights.size(), to_string(m.domain.kind),
                       m.camera.width, m.camera.height, bytes / 1e6);
           std::printf("  %s x [%.3f, %.3f]  y [%.3f, %.3f]  z [%.3f, %.3f]\n",
                       planar ? "positions (m)" : "directions", lo.x, hi.x, lo.y, hi.y, lo.z, hi.z);
           std::printf(
               "  object   (%.3f, %.3f, %.3f) m\n  ambient  %s\n  captured %s by %s (plan %s)\n",
               m.domain.object_center.x, m.domain.object_center.y, m.domain.object_center.z,
               m.ambient ? m.ambient->file.c_str() : "mean of the images",
               m.capture_created.c_str(), m.capture_device.c_str(), m.capture_plan.c_str());
           std::printf(
               "  memory   %.1f MB a decoded image, %.1f MB all; the cache keeps %.0f MB "
               "(--cache-mb; a quarter of this machine's memory)\n",
               pixels_bytes / 1e6, pixels_bytes * double(m.lights.size()) / 1e6, budget / 1e6);
           if (m.flow)
             std::printf(
                 "  flow     %zu fields of %dx%d (1/%d), %.1f MB, %s (vlight prepare --flow)\n",
                 m.flow->edges.size(), m.flow->width, m.flow->height, m.flow->scale,
                 flow_bytes / 1e6, m.flow->created.c_str());
           if (rec) {
             std::printf(
                 "  method   %s (recommended: %.2f dB %s over %d queries, %.2f ms per "
                 "frame; eval --auto --save, %s)\n",
                 rec->method.c_str(), rec->psnr_srgb8_db, rec->protocol.c_str(), rec->queries,
                 rec->ms_per_frame, rec->created.c_str());
             if (!rec->model.empty()) std::printf("  model    %s\n", rec->model.c_str());
           } else {
             std::printf("  method   %s (the default; none recommended)\n",
                         std::string(kDefaultMethod).c_str());
           }
         }
         return kExitOk;
       }});
}

}  // namespace vlight::cli
