// vlight render PKG --pos X,Y,Z [--dir X,Y,Z] [--cone DEG] ... -o OUT.(exr|png)
// vlight render PKG --path PATH.csv -o DIR/   (one frame per pose, plus a contact sheet)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "cli_common.h"
#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/package.h"
#include "vlight/lightfield/pose_path.h"
#include "vlight/lightfield/progress.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::cli {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

namespace {

struct RenderCommand {
  std::string package, output, pos, dir, path, method = "knn:4", format = "png";
  std::optional<double> cone_deg;
  double falloff = 0.2, ambient = 0.0, intensity = 1.0;
  int sheet_width = 0;  // contact-sheet thumbnail width, 0 = automatic
  bool json = false, quiet = false;

  nlohmann::json frame_json(const FrameInfo& info, const Relighter& r) const {
    nlohmann::json w = nlohmann::json::array();
    for (const Weight& x : info.weights)
      w.push_back({{"light", r.grid().sample(x.sample).id}, {"weight", x.weight}});
    return {{"status", to_string(info.query.status)},
            {"lit", info.query.lit},
            {"fell_back", info.weights.fell_back},
            {"plane_point", to_json(info.query.plane_point)},
            {"weights", w}};
  }

  int run() {
    // Validate the command line first (exit 2), then the data (exit 1).
    auto method_spec = parse_method(method);
    if (!method_spec) throw UsageError{"--method: " + method_spec.message()};
    RelightOptions ropt;
    ropt.method = *method_spec;
    ropt.ambient_t = ambient;
    if (Status s = ropt.check(); !s) throw UsageError{"--" + s.message()};
    if (path.empty() == pos.empty())
      throw UsageError{"give either --pos (one frame) or --path (a sequence)"};
    if (format != "png" && format != "exr") throw UsageError{"--format: use png or exr"};
    VirtualLight base;
    base.falloff = falloff;
    base.intensity = glm::dvec3(intensity);
    base.cone_half_angle_deg = cone_deg;
    std::optional<glm::dvec3> position, direction;
    if (!pos.empty()) {
      position = parse_vec3("--pos", pos);
      if (!dir.empty()) direction = parse_vec3("--dir", dir);
      std::string ext = fs::path(output).extension().string();
      if (ext != ".png" && ext != ".exr" && ext != ".PNG" && ext != ".EXR")
        throw UsageError{"-o: '" + output + "' must end in .png or .exr"};
    } else if (!dir.empty()) {
      throw UsageError{"--dir goes with --pos (a path gives each pose's direction)"};
    }

    auto pkg = Package::open(package);
    if (!pkg) return fail(pkg.error());
    auto relighter = Relighter::create(*pkg, ropt);
    if (!relighter) return fail(relighter.error());
    auto display = DisplayTransform::create();
    if (!display) return fail(display.error());

    auto write_frame = [&](const fs::path& file, const Image& frame) -> Status {
      std::string ext = file.extension().string();
      if (ext == ".exr" || ext == ".EXR") return write_exr(file, frame);
      std::vector<uint8_t> bytes;
      display->to_srgb8(frame, &bytes);
      return write_png8(file, frame.width, frame.height, 3, bytes);
    };

    Image frame;
    if (!pos.empty()) {
      VirtualLight light = base;
      light.position = *position;
      light.direction = direction ? *direction : pkg->manifest().domain.object_center - *position;
      auto info = relighter->render(light, &frame);
      if (!info) return fail(info.error());
      if (Status s = write_frame(output, frame); !s) return fail(s.error());
      if (json) {
        nlohmann::json j = frame_json(*info, *relighter);
        j["output"] = output;
        j["method"] = ropt.method.name();
        print_json(j);
      } else {
        std::printf("wrote %s (%s, %d light%s)\n", output.c_str(), to_string(info->query.status),
                    info->weights.count, info->weights.count == 1 ? "" : "s");
      }
      return kExitOk;
    }

    auto poses = read_pose_path(path, cone_deg);
    if (!poses) return fail(poses.error());
    fs::path dir_out(output);
    std::error_code ec;
    fs::create_directories(dir_out, ec);
    if (ec || !fs::is_directory(dir_out))
      return fail(output + ": cannot create the output directory" +
                  (ec ? ": " + ec.message() : ""));
    const Camera& cam = pkg->manifest().camera;
    const int n = int(poses->size());
    const int columns = std::max(1, int(std::ceil(std::sqrt(n * 1.5))));
    const int tw = sheet_width > 0 ? sheet_width : std::min(cam.width, std::max(64, 1600 / columns));
    const int th = std::max(1, int(std::lround(double(tw) * cam.height / cam.width)));
    std::vector<Image> thumbs;
    nlohmann::json frames = nlohmann::json::array();
    Progress progress("render", n, !quiet);
    std::vector<double> render_ms;  // per frame; the first ones include loading images
    for (int i = 0; i < n; ++i) {
      VirtualLight light = (*poses)[i];
      light.falloff = falloff;
      light.intensity = base.intensity;
      auto t0 = std::chrono::steady_clock::now();
      auto info = relighter->render(light, &frame);
      render_ms.push_back(
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
      if (!info) return fail(info.error());
      char name[64];
      std::snprintf(name, sizeof(name), "frame_%04d.%s", i, format.c_str());
      if (Status s = write_frame(dir_out / name, frame); !s) return fail(s.error());
      Image thumb = resize(frame, tw, th);
      display->apply(thumb);
      thumbs.push_back(std::move(thumb));
      nlohmann::json f = frame_json(*info, *relighter);
      f["file"] = (dir_out / name).string();
      frames.push_back(f);
      progress.advance();
    }
    progress.finish();
    std::sort(render_ms.begin(), render_ms.end());
    const double median_ms = render_ms[render_ms.size() / 2];
    Image sheet = tile_images(thumbs, columns, 4, 0.1f);
    fs::path sheet_file = dir_out / "contact_sheet.png";
    if (Status s = write_png_display(sheet_file, sheet); !s) return fail(s.error());
    if (json) {
      print_json({{"frames", frames}, {"contact_sheet", sheet_file.string()},
                  {"method", ropt.method.name()}, {"median_render_ms", median_ms}});
    } else {
      std::printf("wrote %d frames to %s/ (frame_0000.%s ... frame_%04d.%s)\n", n,
                  dir_out.string().c_str(), format.c_str(), n - 1, format.c_str());
      std::printf("contact sheet: %s\n", sheet_file.string().c_str());
      std::printf("median render time %.2f ms/frame (%dx%d, %s)\n", median_ms, cam.width,
                  cam.height, ropt.method.name().c_str());
    }
    return kExitOk;
  }
};

}  // namespace

void add_render(CLI::App& root, std::vector<Subcommand>* out) {
  auto cmd = std::make_shared<RenderCommand>();
  CLI::App* app = root.add_subcommand("render", "Relight a package for a virtual light (or a path of them)");
  app->add_option("package", cmd->package, "Package directory (NAME.vlight)")->required();
  app->add_option("--pos", cmd->pos, "Light position X,Y,Z (m, rig frame); in a directional "
                                     "package, the light's direction from the object");
  app->add_option("--dir", cmd->dir, "Light direction X,Y,Z (default: towards the object centre)");
  app->add_option("--cone", cmd->cone_deg, "Cone half-angle in degrees, (0, 90); none = "
                                           "omnidirectional point light")
      ->check(CLI::Range(1e-6, 89.999));
  app->add_option("--falloff", cmd->falloff, "Fraction of the cone over which its edge fades")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app->add_option("--intensity", cmd->intensity, "Light intensity relative to the captured lights")
      ->check(CLI::Range(0.0, 1e6))->capture_default_str();
  app->add_option("--method", cmd->method, "nearest | knn:K | delaunay")->capture_default_str();
  app->add_option("--ambient", cmd->ambient, "t of Eq. 1: I = (1 - t) K S + t A, in [0, 1]")
      ->check(CLI::Range(0.0, 1.0))->capture_default_str();
  app->add_option("--path", cmd->path, "Pose CSV: px,py,pz,dx,dy,dz[,cone_deg] per row");
  app->add_option("-o,--output", cmd->output, "OUT.exr / OUT.png, or a directory with --path")
      ->required();
  app->add_option("--format", cmd->format, "Frame format with --path: png or exr")->capture_default_str();
  app->add_option("--sheet-width", cmd->sheet_width, "Contact-sheet thumbnail width in pixels")
      ->check(CLI::Range(8, 4096));
  app->add_flag("--json", cmd->json, "Print a JSON report on stdout");
  app->add_flag("-q,--quiet", cmd->quiet, "No progress on stderr");
  out->push_back({app, [cmd]() { return cmd->run(); }});
}

}  // namespace vlight::cli
