// vlight capture plan | synth
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "cli_common.h"
#include "vlight/capture/calibrate.h"
#include "vlight/capture/ingest.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/capture/synth.h"
#include "vlight/lightfield/display.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/limits.h"
#include "vlight/modes/modes.h"

namespace vlight::cli {
namespace fs = std::filesystem;
using namespace vlight::capture;

namespace {

struct PlanCommand {
  std::string preset, levels, output, draw;
  double z = 0.0;
  ReportOptions report;

  int run() {
    if (preset.empty() && levels.empty()) throw UsageError{"give either --preset or --levels"};
    Expected<CapturePlan> plan = Error{};
    if (!preset.empty()) {
      plan = preset_plan(preset);
      if (!plan) throw UsageError{"--preset: " + plan.message()};
    } else {
      auto lv = parse_levels(levels);
      if (!lv) throw UsageError{"--levels: " + lv.message()};
      plan = make_grid_plan(*lv, z);
      if (!plan) return fail(plan.error());
    }
    // The drawing first: if it fails, no plan is written either.
    if (!draw.empty())
      if (Status s = draw_plan(draw, *plan); !s) return fail(s.error());
    if (Status s = write_plan(output, *plan); !s) return fail(s.error());
    const double travel = travel_length_m(*plan);
    if (report.json) {
      nlohmann::json j{{"plan", output},
                       {"lights", plan->size()},
                       {"domain", plan->directional() ? "directional" : "planar"},
                       {"travel_m", travel},
                       {"source", plan->source}};
      if (!draw.empty()) j["drawing"] = draw;
      print_json(j);
    } else {
      std::printf("wrote %s: %zu %s (%s), travel %.2f m%s\n", output.c_str(), plan->size(),
                  plan->directional() ? "light directions" : "lights", plan->source.c_str(), travel,
                  plan->directional() ? " on a 1 m dome" : "");
      if (!draw.empty()) std::printf("drawing: %s\n", draw.c_str());
    }
    return kExitOk;
  }
};

struct SynthCommand {
  std::string scene, plan, output, pos, dir, size;
  std::optional<double> cone_deg;
  double falloff = 0.2;
  int spp = 0;
  // Pixels of one rendered image (a synthesis holds several float buffers of its size): 32 M by
  // default (8192 x 4096), --max-pixels raises it up to the image limit.
  int64_t max_pixels = int64_t{1} << 25;
  ReportOptions report;

  Expected<Scene> load() const {
    Expected<Scene> s =
        scene.empty() ? Expected<Scene>(sample_scene()) : load_scene_or_embedded(scene);
    if (!s) return s;
    if (!size.empty()) {
      int w = 0, h = 0;
      char x = 0;
      if (std::sscanf(size.c_str(), "%d%c%d", &w, &x, &h) != 3 || x != 'x' || w < 1 || h < 1 ||
          w > kMaxImageDimension || h > kMaxImageDimension)
        throw UsageError{"--size: expected WIDTHxHEIGHT, got '" + size + "'"};
      if (int64_t(w) * h > max_pixels)
        throw UsageError{"--size: " + size + " is " + std::to_string(int64_t(w) * h) +
                         " pixels, more than the limit of " + std::to_string(max_pixels) +
                         " (--max-pixels raises it)"};
      *s = resized(std::move(*s), w, h);  // same field of view, new size
    }
    // A scene file's own size is held to the same limit (a data error: it names the file).
    if (const int64_t px = int64_t(s->camera.width) * s->camera.height; px > max_pixels)
      return Error{(scene.empty() ? std::string("the sample scene") : scene) +
                   ": camera: " + std::to_string(s->camera.width) + "x" +
                   std::to_string(s->camera.height) + " is " + std::to_string(px) +
                   " pixels, more than the limit of " + std::to_string(max_pixels) +
                   " (--max-pixels raises it; --size renders it smaller)"};
    if (spp > 0) s->samples_per_pixel = spp;
    return s;
  }

  int run() {
    const bool frame_mode = !pos.empty();
    if (!frame_mode && plan.empty())
      throw UsageError{"give either --plan (a package) or --pos (one ground-truth frame)"};
    auto s = load();
    if (!s) return fail(s.error());
    if (frame_mode) {
      lightfield::VirtualLight light;
      light.position = parse_vec3("--pos", pos);
      light.direction = dir.empty() ? s->object_center - light.position : parse_vec3("--dir", dir);
      light.cone_half_angle_deg = cone_deg;
      light.falloff = falloff;
      std::string ext = fs::path(output).extension().string();
      if (ext != ".exr" && ext != ".png")
        throw UsageError{"-o: '" + output + "' must end in .exr or .png"};
      auto renderer = SynthRenderer::create(*s);
      if (!renderer) return fail(renderer.error());
      lightfield::Image img = renderer->render(light);
      if (Status st = lightfield::write_image(output, img); !st) return fail(st.error());
      if (report.json)
        print_json({{"output", output},
                    {"width", img.width},
                    {"height", img.height},
                    {"rays", renderer->rays_traced()}});
      else
        std::printf("wrote %s (%dx%d ground truth)\n", output.c_str(), img.width, img.height);
      return kExitOk;
    }
    auto p = read_plan(plan);
    if (!p) return fail(p.error());
    SynthOptions opt;
    opt.progress = !report.quiet;
    if (Status st = synth_package(*s, *p, output, opt); !st) return fail(st.error());
    if (report.json)
      print_json({{"package", output},
                  {"lights", p->size()},
                  {"domain", p->directional() ? "directional" : "planar"},
                  {"width", s->camera.width},
                  {"height", s->camera.height}});
    else
      std::printf("wrote %s: %zu images (%s), %dx%d\n", output.c_str(), p->size(),
                  p->directional() ? "distant lights" : "point lights", s->camera.width,
                  s->camera.height);
    return kExitOk;
  }
};

// The sphere options of `capture calibrate` and `capture ingest --calibrate`.
struct SphereOptions {
  std::vector<std::string> spheres;  // "auto" or CX,CY,R each
  double radius_m = 0;
  std::string camera;

  void add(CLI::App* app) {
    app->add_option("--sphere", spheres,
                    "A calibration sphere's outline CX,CY,R in pixels (repeat for each), or auto "
                    "(the default: found in the photographs)")
        ->allow_extra_args(false);  // one value each: a folder after it stays the folder
    app->add_option("--sphere-radius", radius_m,
                    "The spheres' radius in metres: with --camera and two spheres or more, each "
                    "light's position (a near light), not only its direction")
        ->check(finite_number())
        ->check(CLI::Range(1e-4, 100.0));
    app->add_option("--camera", camera,
                    "The camera's intrinsics (JSON: width, height and fov_y_deg or fx, fy[, cx, "
                    "cy]): perspective rays; without it an orthographic model")
        ->check(CLI::ExistingFile);
  }
  CalibrateOptions options(bool quiet, bool skip_bad) const {
    CalibrateOptions o;
    for (const std::string& s : spheres) {
      if (s == "auto") continue;
      const std::vector<double> v = parse_numbers("--sphere", s, "CX,CY,R (pixels) or auto");
      if (v.size() != 3 || !(v[2] >= 4) || !(std::abs(v[0]) <= 1e6) || !(std::abs(v[1]) <= 1e6) ||
          !(v[2] <= 1e6))
        throw UsageError{"--sphere: expected CX,CY,R in pixels (R >= 4) or auto, got '" + s + "'"};
      o.spheres.push_back({{v[0], v[1]}, v[2]});
    }
    if (!o.spheres.empty() && o.spheres.size() != spheres.size())
      throw UsageError{"--sphere: either auto or outlines, not both"};
    o.sphere_radius_m = radius_m;
    o.progress = !quiet;
    o.skip_bad = skip_bad;
    return o;
  }
  // The camera, read (a data error names the file).
  Status read_camera(CalibrateOptions* o) const {
    if (camera.empty()) return {};
    auto c = modes::read_intrinsics(camera);
    if (!c) return c.error();
    o->camera = *c;
    return {};
  }
};

struct CalibrateCommand {
  std::string photos, output, draw;
  SphereOptions sphere;
  bool skip_bad = false;
  ReportOptions report;

  int run() {
    std::string ext = fs::path(output).extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (ext != ".lp" && ext != ".csv")
      throw UsageError{"-o: '" + output + "' must end in .lp (directions) or .csv (positions)"};
    if (!draw.empty() && fs::path(draw).extension() != ".png")
      throw UsageError{"--draw: '" + draw + "' must end in .png"};
    CalibrateOptions o = sphere.options(report.quiet, skip_bad);
    if (ext == ".csv" && (sphere.radius_m <= 0 || sphere.camera.empty()))
      throw UsageError{"-o " + output +
                       ": positions need --sphere-radius, --camera and two spheres or more "
                       "(directions: write a .lp)"};
    // Nothing is written among the photographs (the next run would take it for one).
    std::error_code ec;
    const fs::path folder = fs::weakly_canonical(photos, ec);
    for (const std::string* f : {&output, &draw})
      if (!f->empty() && fs::weakly_canonical(fs::absolute(*f).parent_path(), ec) == folder)
        throw UsageError{"'" + *f + "' is in the photographs' folder: write it elsewhere"};
    if (Status s = sphere.read_camera(&o); !s) return fail(s.error());
    auto files = list_photographs(photos);
    if (!files) return fail(files.error());
    // File names the light file cannot hold, before any work: a CSV's comma or leading '#', an
    // .lp's whitespace.
    for (const auto& f : *files) {
      const std::string n = f.filename().string();
      if (ext == ".csv" ? (n.find(',') != std::string::npos || n[0] == '#')
                        : n.find_first_of(" \t") != std::string::npos)
        return fail(f.string() + ": its name cannot be written in a " + ext + " file (rename it)");
    }
    auto cal = calibrate(*files, o);
    if (!cal) return fail(cal.error());
    if (ext == ".csv" && !cal->positions())
      return fail(output + ": positions need two spheres or more; " +
                  std::to_string(cal->spheres.size()) + " found (give them with --sphere)");
    // The light file, then the drawing (a light file without its drawing is still of use).
    if (Status s = write_calibration(output, *cal); !s) return fail(s.error());
    if (!draw.empty())
      if (Status s = draw_calibration(draw, *cal); !s) return fail(s.error());
    for (const auto& r : cal->rejected)
      std::fprintf(stderr, "vlight: skipped: %s: %s\n", r.file.c_str(), r.reason.c_str());
    if (report.json) {
      auto j = nlohmann::json::parse(calibration_json(*cal));
      j["output"] = output;
      if (!draw.empty()) j["drawing"] = draw;
      print_json(j);
      return kExitOk;
    }
    std::printf("wrote %s: %zu lights from %zu sphere%s (%zu photographs skipped)\n",
                output.c_str(), cal->lights.size(), cal->spheres.size(),
                cal->spheres.size() == 1 ? "" : "s", cal->rejected.size());
    if (cal->plane)
      std::printf(
          "the lights' plane: normal %.4f,%.4f,%.4f at %.4f m, RMS %.4f m, largest %.4f m\n",
          cal->plane->normal.x, cal->plane->normal.y, cal->plane->normal.z, cal->plane->distance_m,
          cal->plane->rms_m, cal->plane->max_m);
    if (!draw.empty()) std::printf("drawing: %s\n", draw.c_str());
    return kExitOk;
  }
};

struct IngestCommand {
  IngestOptions options;
  std::string output, crop;
  ReportOptions report;
  bool calibrate_lights = false;
  SphereOptions sphere;
  std::vector<std::string> calibration_skipped;  // "file: why", from the calibration

  int run() {
    if (!crop.empty()) {
      std::array<int, 4> r{};
      char tail = 0;
      if (std::sscanf(crop.c_str(), "%d,%d,%d,%d%c", &r[0], &r[1], &r[2], &r[3], &tail) != 4)
        throw UsageError{"--crop: expected X,Y,W,H (pixels), got '" + crop + "'"};
      options.crop = r;
    }
    options.progress = !report.quiet;
    if (calibrate_lights && (!options.plan.empty() || !options.lp.empty() || !options.csv.empty()))
      throw UsageError{
          "--calibrate: the lights come from the spheres, not from --plan, --lp or --csv"};
    if (!calibrate_lights &&
        (!sphere.spheres.empty() || sphere.radius_m > 0 || !sphere.camera.empty()))
      throw UsageError{"--sphere, --sphere-radius and --camera need --calibrate"};
    if (calibrate_lights) {  // the lights from the spheres in the photographs themselves
      CalibrateOptions co = sphere.options(report.quiet, options.skip_bad);
      if (Status s = sphere.read_camera(&co); !s) return fail(s.error());
      auto files = list_photographs(options.folder);
      if (!files) return fail(files.error());
      auto cal = calibrate(*files, co);
      if (!cal) return fail(cal.error());
      if (sphere.radius_m > 0 && co.camera && !cal->positions())
        return fail(options.folder.string() + ": positions need two spheres or more; " +
                    std::to_string(cal->spheres.size()) +
                    " found (give them with --sphere, or leave out --sphere-radius for "
                    "directions)");
      for (const auto& r : cal->rejected) calibration_skipped.push_back(r.file + ": " + r.reason);
      options.camera = co.camera;
      options.lights_directional = !cal->positions();
      for (const auto& l : cal->lights)
        options.lights.push_back({l.file, cal->positions() ? *l.position : l.direction});
      options.lights_source = std::string("calibrated from ") +
                              std::to_string(cal->spheres.size()) +
                              (cal->spheres.size() == 1 ? " sphere" : " spheres");
    }
    // Option errors (which light file, crop, sizes) are usage errors; a missing folder is data.
    if (Status s = options.check(); !s) {
      if (s.message().rfind(options.folder.string(), 0) == 0) return fail(s.error());
      throw UsageError{"--" + s.message()};
    }
    InterruptGuard guard;  // Ctrl-C stops after the photographs in hand: resumable
    bool stopped = false;  // the ingest stopped for the signal (not failed for another reason)
    options.on_image = [&stopped](int, int) { return !(stopped = stopped || interrupted()); };
    auto done = ingest(options, output);
    if (!done && stopped) {
      std::fprintf(stderr, "vlight: %s\n", done.message().c_str());
      return 128 + interrupting_signal();  // 130 for Ctrl-C, as a shell reports it
    }
    if (!done) return fail(done.error());
    for (const auto& w : done->warnings) std::fprintf(stderr, "vlight: warning: %s\n", w.c_str());
    done->skipped.insert(done->skipped.begin(), calibration_skipped.begin(),
                         calibration_skipped.end());
    for (const auto& s : done->skipped) std::fprintf(stderr, "vlight: skipped: %s\n", s.c_str());
    if (report.json) {
      print_json({{"package", output},
                  {"images", done->images},
                  {"reused", done->reused},
                  {"skipped", done->skipped},
                  {"warnings", done->warnings}});
    } else {
      std::printf("wrote %s: %d images (%d reused from an interrupted run, %zu skipped)\n",
                  output.c_str(), done->images, done->reused, done->skipped.size());
    }
    return kExitOk;
  }
};

}  // namespace

void add_capture(CLI::App& root, std::vector<Subcommand>* out) {
  CLI::App* capture = root.add_subcommand("capture", "Plan and synthesise captures");
  capture->require_subcommand(1);

  auto plan = std::make_shared<PlanCommand>();
  CLI::App* p = capture->add_subcommand(
      "plan", "Write a capture plan (light positions or directions in capture order)");
  auto* preset = p->add_option(
      "--preset", plan->preset,
      "Preset: naemura2002 (8x8 @ 0.18 m + 8x8 @ 0.09 m); dome[:ELEVxCOUNT,...] (distant lights "
      "in rings at ELEV degrees above the object's plane, + the zenith; default dome:" +
          std::string(kDefaultDomeSpec) +
          ", 49 lights); dome-queries[:ELEVxCOUNT,...] (held-out directions between that dome's "
          "rings, to render ground truth from)");
  p->add_option("--levels", plan->levels, "Multi-level grid, e.g. 8x8@0.18,8x8@0.09 (metres)")
      ->excludes(preset);
  p->add_option("--z", plan->z, "Plane Z of the lights (m)")
      ->check(finite_number())
      ->check(CLI::Range(-kMaxCoordinateM, kMaxCoordinateM))
      ->capture_default_str();
  p->add_option("-o,--output", plan->output, "PLAN.json")->required()->check(outside_packages());
  p->add_option("--draw", plan->draw, "Also draw the plan to this PNG")->check(outside_packages());
  plan->report.add(p, "Print a JSON report on stdout", false);
  out->push_back({p, [plan]() { return plan->run(); }});

  auto synth = std::make_shared<SynthCommand>();
  CLI::App* s = capture->add_subcommand(
      "synth", "Synthetic capture (Embree): a package from a plan, or one ground-truth frame");
  s->add_option("--scene", synth->scene,
                "Scene JSON, or an embedded scene: sample (the default), dome (for dome plans)");
  auto* plan_opt =
      s->add_option("--plan", synth->plan,
                    "PLAN.json: render one image per planned light (a plan of directions: distant "
                    "lights, a directional package)");
  auto* pos = s->add_option("--pos", synth->pos, "Ground truth: light position X,Y,Z (m)")
                  ->excludes(plan_opt);
  s->add_option("--dir", synth->dir, "Ground truth: light direction X,Y,Z")->needs(pos);
  s->add_option("--cone", synth->cone_deg,
                "Ground truth: cone half-angle (degrees); none = point light")
      ->needs(pos)
      ->check(finite_number())
      ->check(CLI::Range(1e-6, 89.999));
  s->add_option("--falloff", synth->falloff, "Fraction of the cone over which its edge fades")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  s->add_option("--size", synth->size, "Override the scene's image size, WIDTHxHEIGHT");
  s->add_option("--max-pixels", synth->max_pixels,
                "Largest image synthesised, in pixels (default 33554432 = 8192x4096)")
      ->check(CLI::Range(int64_t{1}, kMaxImagePixels));
  s->add_option("--spp", synth->spp, "Override samples per pixel (1, 4, 9, ...)")
      ->check(CLI::Range(1, 64));
  s->add_option("-o,--output", synth->output, "PKG.vlight (with --plan) or OUT.exr (with --pos)")
      ->check(outside_packages())
      ->required();
  synth->report.add(s);
  out->push_back({s, [synth]() { return synth->run(); }});

  auto ing = std::make_shared<IngestCommand>();
  CLI::App* g = capture->add_subcommand(
      "ingest", "Package real photographs: a folder plus a plan, an RTI .lp or a file,x,y,z CSV");
  g->add_option("folder", ing->options.folder,
                "Folder of photographs (any format OpenImageIO reads)")
      ->required();
  g->add_option("--plan", ing->options.plan, "vlight plan: photographs in file-name order");
  g->add_option("--lp", ing->options.lp, "RTI .lp light directions (a directional package)");
  g->add_option("--csv", ing->options.csv, "CSV of file,x,y,z light positions (m, rig frame)");
  g->add_option("--colorspace", ing->options.colorspace,
                "Colour space of the photographs: srgb, linear, or one of the OCIO config's")
      ->capture_default_str();
  g->add_option("--ocio", ing->options.ocio_config, "OCIO config for --colorspace (default $OCIO)");
  g->add_option("--ambient", ing->options.ambient,
                "Dark frame / ambient photograph: subtracted, kept");
  g->add_flag("--normalize-exposure", ing->options.normalize_exposure,
              "Scale each photograph by its EXIF exposure relative to the first");
  g->add_option("--crop", ing->crop, "Crop X,Y,W,H in photograph pixels");
  g->add_option("--max-size", ing->options.max_size, "Longest side after cropping (0 = keep)")
      ->check(CLI::Range(0, kMaxImageDimension));
  g->add_flag("--skip-bad", ing->options.skip_bad,
              "Leave out bad photographs (reported) instead of stopping");
  g->add_flag("--calibrate", ing->calibrate_lights,
              "Find each light from the calibration spheres in the photographs (as capture "
              "calibrate: positions with --sphere-radius, --camera and two spheres, else "
              "directions)");
  ing->sphere.add(g);
  g->add_option("-o,--output", ing->output, "PKG.vlight")->required()->check(outside_packages());
  ing->report.add(g);
  out->push_back({g, [ing]() { return ing->run(); }});

  auto cal = std::make_shared<CalibrateCommand>();
  CLI::App* c = capture->add_subcommand(
      "calibrate",
      "Each photograph's light from the highlights on glossy spheres beside the object: an RTI "
      ".lp of directions, or a file,x,y,z CSV of positions (two spheres or more)");
  c->add_option("photos", cal->photos, "Folder of photographs (in file-name order)")->required();
  cal->sphere.add(c);
  c->add_option("-o,--output", cal->output, "LIGHTS.lp (directions) or LIGHTS.csv (positions)")
      ->required()
      ->check(outside_packages());
  c->add_option("--draw", cal->draw,
                "Also draw the check: the photographs' mean with each sphere, each highlight "
                "and its number (PNG)")
      ->check(outside_packages());
  c->add_flag("--skip-bad", cal->skip_bad,
              "Leave out photographs without a clear highlight (reported) instead of stopping");
  cal->report.add(c,
                  "Print every figure as JSON on stdout: spheres, lights with residuals, "
                  "skipped photographs and why, the lights' plane");
  out->push_back({c, [cal]() { return cal->run(); }});
}

}  // namespace vlight::cli
