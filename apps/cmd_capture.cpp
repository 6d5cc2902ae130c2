// vlight capture plan | synth
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "cli_common.h"
#include "vlight/capture/ingest.h"
#include "vlight/capture/plan.h"
#include "vlight/capture/scene.h"
#include "vlight/capture/synth.h"
#include "vlight/lightfield/display.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/limits.h"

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

struct IngestCommand {
  IngestOptions options;
  std::string output, crop;
  ReportOptions report;

  int run() {
    if (!crop.empty()) {
      std::array<int, 4> r{};
      char tail = 0;
      if (std::sscanf(crop.c_str(), "%d,%d,%d,%d%c", &r[0], &r[1], &r[2], &r[3], &tail) != 4)
        throw UsageError{"--crop: expected X,Y,W,H (pixels), got '" + crop + "'"};
      options.crop = r;
    }
    options.progress = !report.quiet;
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
  g->add_option("-o,--output", ing->output, "PKG.vlight")->required()->check(outside_packages());
  ing->report.add(g);
  out->push_back({g, [ing]() { return ing->run(); }});
}

}  // namespace vlight::cli
