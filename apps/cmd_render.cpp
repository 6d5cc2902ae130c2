// vlight render PKG --pos X,Y,Z [--dir X,Y,Z] [--cone DEG] ... -o OUT.(exr|png)
// vlight render PKG --path PATH.csv -o DIR/   (one frame per pose, plus a contact sheet)
// vlight render MODEL.(ptm|rti|exr) ...      (a fitted model file: no package, no cone)
#include <tbb/task_group.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "cli_common.h"
#include "vlight/interop/layers_exr.h"
#include "vlight/interop/rti_formats.h"
#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/frame_sink.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/pose_path.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::cli {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

namespace {

struct RenderCommand {
  std::string package, method = std::string(kDefaultMethod), space, model;
  FrameOutputOptions out;
  bool method_given = false;
  PoseOptions pose;
  ReportOptions report;
  double falloff = 0.2, ambient = kDefaultAmbientT, intensity = 1.0, cache_mb = -1;
  bool ambient_given = false;
  int sheet_width = 0;  // contact-sheet thumbnail width, 0 = automatic
  bool layers = false;

  // What renders the frames: a package's relighter, or a model file on its own.
  struct Source {
    std::optional<Package> package;
    std::optional<Relighter> relighter;
    std::optional<FittedModel> model;
    int width = 0, height = 0;
    std::string method;
    glm::dvec3 object_center{0.0};

    Expected<FrameInfo> render(const VirtualLight& light, Image* out) {
      return relighter ? relighter->render(light, out) : render_model(*model, light, out);
    }
    int light_id(int sample) const {
      return relighter ? relighter->grid().sample(sample).id : sample;
    }
    nlohmann::json frame_json(const FrameInfo& info) const {
      nlohmann::json w = nlohmann::json::array();
      for (const Weight& x : info.weights)
        w.push_back({{"light", light_id(x.sample)}, {"weight", x.weight}});
      nlohmann::json j = {{"status", to_string(info.query.status)},
                          {"lit", info.query.lit},
                          {"fell_back", info.weights.fell_back},
                          {"plane_point", to_json(info.query.plane_point)},
                          {"weights", w}};
      if (glm::length(info.model_direction) > 0)
        j["model_direction_rti"] = to_json(info.model_direction);
      return j;
    }
  };

  // The command line's checks that CLI11 cannot state (exit 2), into the relighter's options.
  RelightOptions relight_options() const {
    auto method_spec = parse_method(!method_given && !model.empty() ? "neural" : method);
    if (!method_spec) throw UsageError{"--method: " + method_spec.message()};
    RelightOptions ropt;
    ropt.method = *method_spec;
    ropt.ambient_t = ambient;
    if (Status s = ropt.check(); !s) throw UsageError{"--" + s.message()};
    pose.check(true);
    ropt.space = parse_space_option(space);
    if (ropt.space == FitSpace::kDisplay && !ropt.method.traits().display_space)
      throw UsageError{"--space display: " + ropt.method.name() +
                       " blends scene-linear values only"};
    ropt.progress = !report.quiet;
    ropt.model_file = model;
    if (!model.empty() && !ropt.method.traits().trained)
      throw UsageError{"--model: for a trained method (neural, neural-student), not " +
                       ropt.method.name()};
    return ropt;
  }

  // A model file (.ptm, .rti, a vlight model EXR: what a package's options cannot apply to is
  // a usage error) or a package directory.
  Expected<std::unique_ptr<Source>> open_source(const RelightOptions& ropt) const {
    auto src = std::make_unique<Source>();
    std::error_code ec;
    if (fs::is_regular_file(package, ec)) {
      const std::string_view entry = ropt.method.entry->name;
      if (method_given && !ropt.method.traits().trained)
        throw UsageError{
            "--method: a model file is evaluated as it is (--method is for packages; a neural "
            "model's own: neural or neural-student)"};
      if (!model.empty()) throw UsageError{"--model: for a package (this is a model file)"};
      if (pose.cone_deg)
        throw UsageError{"--cone: a model file has no camera for a cone (render a package)"};
      if (ambient_given && ambient > 0)
        throw UsageError{"--ambient: a model file has no ambient view (render a package)"};
      if (layers) throw UsageError{"--layers: a model file has no layers (render a package)"};
      if (!pose.dir.empty())
        throw UsageError{"--dir: a model file is lit from --pos's direction alone"};
      auto m = interop::read_any_model(package);
      if (!m) return m.error();
      if (method_given && entry == "neural-student")
        if (Status s = use_student(&*m); !s) return s.error();
      if (method_given && m->spec.basis != ModelSpec::Basis::kNeural)
        throw UsageError{"--method " + ropt.method.name() + ": " + package + " is " +
                         m->spec.name() + ", not a neural model"};
      src->model.emplace(std::move(*m));
      src->width = src->model->width;
      src->height = src->model->height;
      src->method = src->model->spec.name() + " (" + fs::path(package).filename().string() + ")";
      return src;
    }
    auto p = Package::open(package);
    if (!p) return p.error();
    src->package.emplace(std::move(*p));
    src->package->set_cache_budget(cache_budget_bytes(cache_mb));
    RelightOptions options = ropt;
    if (!method_given && model.empty()) {  // the package's recommendation, when it has one
      if (Status s = apply_recommendation(*src->package, &options); !s) return s.error();
      // In another space than it was measured in, kernel's width is chosen again.
      const MethodSpec& m = options.method;
      if (options.space && *options.space != m.space.value_or(m.traits().default_space))
        options.kernel_width = options.kernel_lambda = 0;
    }
    if (options.space) options.method.space = options.space;  // named as rendered
    auto r = Relighter::create(*src->package, options);
    if (!r) return r.error();
    src->relighter.emplace(std::move(*r));
    const Manifest& m = src->package->manifest();
    src->width = m.camera.width;
    src->height = m.camera.height;
    src->method = options.method.name();
    src->object_center = m.domain.object_center;
    return src;
  }

  VirtualLight light_at(const glm::dvec3& position, const glm::dvec3& direction) const {
    VirtualLight light;
    light.position = position;
    light.direction = direction;
    light.falloff = falloff;
    light.intensity = glm::dvec3(intensity);
    light.cone_half_angle_deg = pose.cone_deg;
    return light;
  }

  // --pos: one frame (or its layers) to a file.
  int render_one(Source& src, FrameSink& sink, const glm::dvec3& position) const {
    const std::optional<glm::dvec3> dir = pose.direction();
    const VirtualLight light = light_at(position, dir ? *dir : src.object_center - position);
    Expected<FrameInfo> info = Error{};
    if (layers) {
      FrameLayers l;
      info = src.relighter->render_layers(light, &l);
      if (!info) return fail(info.error());
      if (Status s = interop::write_layers_exr(out.output, l); !s) return fail(s.error());
    } else {
      Image frame;
      info = src.render(light, &frame);
      if (!info) return fail(info.error());
      if (Status s = sink.write(0, frame); !s) return fail(s.error());
    }
    if (report.json) {
      nlohmann::json j = src.frame_json(*info);
      j["output"] = out.output;
      j["method"] = src.method;
      print_json(j);
    } else if (src.model || src.relighter->model()) {
      std::printf("wrote %s (%s, %s)\n", out.output.c_str(), to_string(info->query.status),
                  src.method.c_str());
    } else {
      std::printf("wrote %s (%s, %d light%s)\n", out.output.c_str(), to_string(info->query.status),
                  info->weights.count, info->weights.count == 1 ? "" : "s");
    }
    return kExitOk;
  }

  // --path: the frame sequence (frame_sink.h) and its contact sheet into a directory.
  int render_path(Source& src, FrameSink& sink) const {
    auto poses = read_pose_path(pose.path, pose.cone_deg);
    if (!poses) return fail(poses.error());
    if (src.model)
      for (const auto& p : *poses)
        if (p.cone_half_angle_deg)
          return fail(pose.path +
                      ": cone_deg: a model file has no camera for a cone (render a package)");
    nlohmann::json frames = nlohmann::json::array();
    const int n = int(poses->size());
    // Read-ahead (issue 14): while frame i renders, a task reads the images nearest the next
    // poses' lights, so that a frame waits for none it can be given in time. Outside any frame
    // they are the cache's most recently used, kept within --cache-mb.
    tbb::task_group ahead;
    auto read_ahead = [&](int i) {
      if (!src.relighter) return;
      ahead.wait();  // one read-ahead at a time
      ahead.run([&src, &poses, i, n] {
        constexpr int kPoses = 2;
        for (int p = i + 1; p <= std::min(n - 1, i + kPoses); ++p)
          src.relighter->prefetch((*poses)[p]);
      });
    };
    auto render_pose = [&](int i, Image* frame) -> Status {
      read_ahead(i);
      VirtualLight light = (*poses)[i];
      light.falloff = falloff;
      light.intensity = glm::dvec3(intensity);
      auto info = src.render(light, frame);
      if (!info) return info.error();
      nlohmann::json f = src.frame_json(*info);
      f["file"] = sink.final_path(i).string();
      frames.push_back(f);
      return {};
    };
    auto median = write_frame_sequence(sink, n, src.width, src.height, sheet_width, render_pose,
                                       !report.quiet);
    ahead.wait();
    if (!median) return fail(median.error());
    const fs::path sheet_file = sink.final_named("contact_sheet.png");
    if (report.json) {
      print_json({{"frames", frames},
                  {"contact_sheet", sheet_file.string()},
                  {"method", src.method},
                  {"median_render_ms", *median}});
    } else {
      std::printf("wrote %d frames to %s/ (frame_0000.%s ... frame_%04d.%s)\n", n,
                  sink.dir().string().c_str(), out.format.c_str(), n - 1, out.format.c_str());
      std::printf("contact sheet: %s\n", sheet_file.string().c_str());
      std::printf("median render time %.2f ms/frame (%dx%d, %s)\n", *median, src.width, src.height,
                  src.method.c_str());
    }
    return kExitOk;
  }

  int run() {
    // The command line first (exit 2), then the data (exit 1). One frame to a file, or a
    // path's frames into a directory (staged, moved in when all are written); PNG through the
    // display transform, created only when a PNG is written.
    const RelightOptions ropt = relight_options();
    const std::optional<glm::dvec3> position = pose.position();
    (void)pose.direction();  // a bad --dir is a usage error before any data is read
    FrameSink sink("-o", out.output, out.format);
    if (Status s = sink.check(position ? 1 : -1, layers); !s) throw UsageError{s.message()};
    auto src = open_source(ropt);
    if (!src) return fail(src.error());
    return position ? render_one(**src, sink, *position) : render_path(**src, sink);
  }
};

}  // namespace

void add_render(CLI::App& root, std::vector<Subcommand>* out) {
  auto cmd = std::make_shared<RenderCommand>();
  CLI::App* app =
      root.add_subcommand("render", "Relight a package for a virtual light (or a path of them)");
  app->add_option("package", cmd->package,
                  "Package directory (NAME.vlight), or a model file (.ptm, .rti, model .exr)")
      ->required();
  cmd->pose.add(
      app,
      "Light position X,Y,Z (m, rig frame; a directional package is lit from the object centre's "
      "direction to it: centre + d for direction d); for a model file, the light's direction "
      "from the object",
      "Light direction X,Y,Z (default: towards the object centre)",
      "Cone half-angle in degrees, (0, 90); none = omnidirectional point light");
  app->add_option("--falloff", cmd->falloff, "Fraction of the cone over which its edge fades")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app->add_option("--intensity", cmd->intensity, "Light intensity relative to the captured lights")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1e6))
      ->capture_default_str();
  app->add_option("--method", cmd->method, "The relighting method:\n" + methods_help())
      ->capture_default_str()
      ->each([cmd](const std::string&) { cmd->method_given = true; });
  app->add_option("--model", cmd->model,
                  "neural, neural-student: the package's trained model file (vlight export "
                  "--model M.exr --method neural); alone, it means --method neural");
  add_space_option(app, &cmd->space);
  add_cache_option(app, &cmd->cache_mb);
  app->add_option("--ambient", cmd->ambient,
                  "t of Eq. 1: I = (1 - t) K S + t A, in [0, 1] (a model file: 0)")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str()
      ->each([cmd](const std::string&) { cmd->ambient_given = true; });
  cmd->out.add(app, "OUT.exr / OUT.png, or a directory with --path");
  cmd->out.format_opt->needs(cmd->pose.path_opt);
  app->add_option("--sheet-width", cmd->sheet_width, "Contact-sheet thumbnail width in pixels")
      ->check(CLI::Range(8, 4096));
  app->add_flag("--layers", cmd->layers,
                "Write one multi-layer EXR with the layers S, M, K, A and I (S.R, S.G, ...)")
      ->needs(cmd->pose.pos_opt);
  cmd->report.add(app);
  out->push_back({app, [cmd]() { return cmd->run(); }});
}

}  // namespace vlight::cli
