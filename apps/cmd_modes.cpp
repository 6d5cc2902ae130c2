// The geometry-based shadow modes (vlight::modes):
// vlight rv --model MESH.obj (--model-pose POSES.csv | --model-at ...) (--pos ... | --path ...) -o
// OUT
//                                                          RV rigid: a measured real object's
//                                                          shadow
// vlight rv --camera FRAMES --intrinsics CAM.json (--pos ... | --path ...) -o OUT
//                                                          RV non-rigid: Eq. 2 on filmed frames
// vlight vr --model MESH.obj (--model-pose ... | --model-at ...) --projector PROJ.json -o FRAME.png
//           [--simulate VIEW.png --room ROOM.json]         VR: the projector's frame (and its room)
// One frame -> OUT.png / OUT.exr; several -> OUT is a directory of frame_NNNN.png, staged and
// moved into place when every frame is written (as render --path).
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include "cli_common.h"
#include "vlight/interop/layers_exr.h"
#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/frame_sink.h"
#include "vlight/lightfield/pose_path.h"
#include "vlight/lightfield/shadow.h"
#include "vlight/lightfield/spot.h"
#include "vlight/modes/modes.h"
#include "vlight/modes/runner.h"

namespace vlight::cli {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

namespace {

// The real (RV) or virtual (VR) object: a mesh and its poses.
struct ModelOptions {
  std::string model, pose_file, at;
  double scale = 1.0;
  CLI::Option* model_opt = nullptr;

  // --model-scale, --model-pose and --model-at need --model; the two poses exclude each other.
  void add(CLI::App* app, const char* what) {
    model_opt = app->add_option("--model", model, what);
    app->add_option("--model-scale", scale, "The mesh's units in metres (uniform scale)")
        ->check(finite_number())
        ->check(CLI::Range(1e-9, 1e9))
        ->capture_default_str()
        ->needs(model_opt);
    auto* pose = app->add_option("--model-pose", pose_file,
                                 "Object poses CSV: px,py,pz,rx_deg,ry_deg,rz_deg per row")
                     ->needs(model_opt);
    app->add_option("--model-at", at, "One object pose: px,py,pz[,rx_deg,ry_deg,rz_deg]")
        ->needs(model_opt)
        ->excludes(pose);
  }
  // Usage checks (exit 2); `required`: --model must be given.
  void check(bool required) const {
    if (model.empty()) {
      if (required) throw UsageError{"--model: the virtual object's mesh (OBJ) is required"};
      return;
    }
    if (pose_file.empty() && at.empty())
      throw UsageError{
          "--model: give the object's pose with either --model-pose POSES.csv or --model-at "
          "px,py,pz[,rx,ry,rz]"};
    if (!at.empty()) parse_at();
  }
  modes::ObjectPose parse_at() const {
    const std::vector<double> v = parse_object_pose("--model-at", at);
    modes::ObjectPose p;
    p.position = {v[0], v[1], v[2]};
    if (v.size() == 6) p.rotation_deg = {v[3], v[4], v[5]};
    return p;
  }
  Expected<std::vector<modes::ObjectPose>> poses() const {
    if (!at.empty()) return std::vector<modes::ObjectPose>{parse_at()};
    return modes::read_object_poses(pose_file);
  }
};

nlohmann::json pose_json(const modes::ObjectPose& p) {
  return {{"position", to_json(p.position)}, {"rotation_deg", to_json(p.rotation_deg)}};
}
nlohmann::json light_json(const VirtualLight& l) {
  nlohmann::json j = {{"position", to_json(l.position)}, {"direction", to_json(l.direction)}};
  if (l.cone_half_angle_deg) j["cone_deg"] = *l.cone_half_angle_deg;
  return j;
}

// ---------------------------------------------------------------------------------------------

struct RvCommand {
  std::string world, camera, intrinsics;
  FrameOutputOptions out;
  ModelOptions model;
  PoseOptions pose;
  ReportOptions report;
  double ambient_level = -1;  // < 0: the world's ambient_level
  modes::ShadowOptions shadow;
  int max_frames = 0;  // 0 = all
  bool check_bright = false, layers = false;

  int run() {
    // The command line first (exit 2), then the data (exit 1).
    const bool rigid = !model.model.empty();
    if (rigid == !camera.empty())
      throw UsageError{
          "give exactly one of --model MESH.obj (RV rigid) or --camera FRAMES (RV non-rigid)"};
    model.check(false);
    if (Status s = shadow.check(); !s) throw UsageError{s.message()};
    pose.check(true);
    const std::optional<glm::dvec3> position = pose.position(), direction = pose.direction();

    const bool device =
        !camera.empty() && camera.size() < 4 &&
        std::all_of(camera.begin(), camera.end(), [](char ch) { return ch >= '0' && ch <= '9'; });
    if (!rigid && device && max_frames == 0)
      throw UsageError{"--camera " + camera + ": a camera device never ends; give --max-frames N"};
    modes::ModeOptions mo;
    mo.mode = rigid ? modes::Mode::kRvRigid : modes::Mode::kRvFilmed;
    mo.world = world;
    mo.ambient_level = ambient_level;
    mo.model = model.model;
    mo.model_scale = model.scale;
    if (rigid) {
      auto p = model.poses();
      if (!p) return fail(p.error());
      mo.poses = std::move(*p);
    }
    mo.camera = camera;
    mo.intrinsics = intrinsics;
    mo.shadow = shadow;
    // The light's path (a single pose is aimed once the world is known) and, for RV rigid, the
    // frame count: the output is checked against it (exit 2) before the mesh and the world load.
    std::vector<VirtualLight> lights;
    if (!position) {
      auto p = read_pose_path(pose.path, pose.cone_deg);
      if (!p) return fail(p.error());
      if (p->empty()) return fail(pose.path + ": no poses");
      lights = std::move(*p);
    }
    FrameSink sink("-o", out.output, out.format);
    int frames = 0;  // -1: not known (a video or a device)
    if (rigid) {
      frames = int(std::max(position ? size_t(1) : lights.size(), mo.poses.size()));
      if (Status s = sink.check(frames, layers); !s) throw UsageError{s.message()};
    }
    // The data: the world, the object or the filmed frames (the modes runner).
    auto runner = modes::ModeRunner::open(mo);
    if (!runner) return fail(runner.error());
    modes::ModeRunner& run = **runner;
    if (position) {
      VirtualLight l;
      l.position = *position;
      l.direction = direction ? *direction : run.scene().object_center - *position;
      if (!(glm::length(l.direction) > 0))
        throw UsageError{"--pos: the light sits at the scene's object_center; give --dir"};
      l.cone_half_angle_deg = pose.cone_deg;
      lights.push_back(l);
    }
    if (!rigid) {
      frames = run.frame_count();
      if (max_frames > 0)
        frames = frames < 0 ? (max_frames == 1 ? 1 : -1) : std::min(frames, max_frames);
      if (Status s = sink.check(frames, layers); !s) throw UsageError{s.message()};
    }
    if (Status s = sink.open(); !s) return fail(s.error());

    nlohmann::json out_frames = nlohmann::json::array();
    std::vector<double> dark;  // per filmed frame
    for (int i = 0; frames < 0 || i < frames; ++i) {
      if (!rigid && max_frames > 0 && i >= max_frames) break;
      const VirtualLight& light = lights[size_t(i) % lights.size()];
      run.advance_pose();
      modes::ModeFrame info;
      auto more = run.step(light, &info);
      if (!more) return fail(more.error());
      if (!*more) break;
      nlohmann::json f = {{"light", light_json(light)}};
      if (rigid) f["object_pose"] = pose_json(info.object_pose);
      if (info.dark_fraction) {
        dark.push_back(*info.dark_fraction);
        f["dark_fraction"] = dark.back();
      }
      const FrameLayers& L = run.layers();
      if (layers) {
        if (Status s = interop::write_layers_exr(out.output, L); !s) return fail(s.error());
      } else if (Status s = sink.write(i, L.I); !s) {
        return fail(s.error());
      }
      f["file"] = sink.final_path(i).string();
      f["shadow_fraction"] = info.shadow_fraction;
      out_frames.push_back(f);
    }
    const int n = int(out_frames.size());
    if (n == 0) return fail(camera + ": no frames");
    if (Status s = sink.commit(); !s) return fail(s.error());

    // The bright-screen assumption (Eq. 2): only the real object should be dark.
    double dark_mean = 0, dark_max = 0;
    int dark_worst = 0;
    for (size_t i = 0; i < dark.size(); ++i) {
      dark_mean += dark[i] / double(dark.size());
      if (dark[i] > dark_max) dark_max = dark[i], dark_worst = int(i);
    }
    if (check_bright) {
      std::fprintf(stderr,
                   "vlight: dark fraction of the filmed frames (luma < t1 = %g): mean %.3f, "
                   "largest %.3f (frame %d)\n",
                   double(shadow.t1), dark_mean, dark_max, dark_worst);
      if (dark_max > 0.5)
        std::fprintf(stderr,
                     "vlight: warning: the bright-screen assumption looks violated: %.0f%% of "
                     "frame %d is darker "
                     "than t1 (more than half the frame is dark)\n",
                     100 * dark_max, dark_worst);
    }
    if (report.json) {
      nlohmann::json j = {{"mode", rigid ? "rigid" : "filmed"},
                          {"world", world.empty() ? std::string("sample scene (embedded)") : world},
                          {"world_path", run.world().planes_only() ? "planes" : "ray traced"},
                          {"output", sink.several() ? sink.dir().string() : out.output},
                          {"frames_written", n},
                          {"frames", out_frames}};
      if (check_bright)
        j["bright_check"] = {{"t1", shadow.t1},
                             {"mean_dark_fraction", dark_mean},
                             {"max_dark_fraction", dark_max},
                             {"worst_frame", dark_worst},
                             {"violated", dark_max > 0.5}};
      print_json(j);
    } else if (!sink.several()) {
      std::printf("wrote %s (%s, %.1f%% of the view in shadow)\n", out.output.c_str(),
                  rigid ? "rigid" : "filmed",
                  100.0 * out_frames[0]["shadow_fraction"].get<double>());
    } else {
      std::printf("wrote %d frames to %s/ (frame_0000.png ... frame_%04d.png)\n", n,
                  sink.dir().string().c_str(), n - 1);
    }
    return kExitOk;
  }
};

// ---------------------------------------------------------------------------------------------

struct VrCommand {
  std::string projector, simulate, room;
  FrameOutputOptions out;
  ModelOptions model;
  double soft_edge = 0.0, ambient_t = lightfield::kDefaultAmbientT,
         ambient_level = -1;  // < 0: the room's ambient_level
  ReportOptions report;

  int run() {
    model.check(true);
    if (!simulate.empty() &&
        fs::path(simulate).lexically_normal() == fs::path(out.output).lexically_normal()) {
      throw UsageError{"--simulate: must differ from -o"};
    }

    auto poses = model.poses();
    if (!poses) return fail(poses.error());
    modes::ModeOptions mo;
    mo.mode = modes::Mode::kVr;
    mo.model = model.model;
    mo.model_scale = model.scale;
    mo.poses = *poses;
    mo.projector = projector;
    mo.soft_edge_px = soft_edge;
    mo.room = !simulate.empty();
    mo.world = room;
    mo.ambient_level = ambient_level;
    mo.shadow.ambient_t = ambient_t;
    const int frames = int(poses->size());
    FrameSink sink("-o", out.output, out.format), view_sink("--simulate", simulate, out.format);
    if (Status s = sink.check(frames, false); !s) throw UsageError{s.message()};
    if (!simulate.empty())
      if (Status s = view_sink.check(frames, false); !s) throw UsageError{s.message()};
    auto runner = modes::ModeRunner::open(mo);
    if (!runner) return fail(runner.error());
    modes::ModeRunner& run = **runner;
    const modes::Projector* pr = run.projector();
    if (Status s = sink.open(); !s) return fail(s.error());
    if (!simulate.empty())
      if (Status s = view_sink.open(); !s) return fail(s.error());

    nlohmann::json out_frames = nlohmann::json::array();
    int64_t in_cone = 0;
    for (int i = 0; i < frames; ++i) {
      run.advance_pose();
      modes::ModeFrame info;
      if (auto ok = run.step(pr->light, &info, mo.room); !ok) return fail(ok.error());
      if (Status s = sink.write(i, run.frame()); !s) return fail(s.error());
      in_cone = info.pixels_counted;
      nlohmann::json f = {{"file", sink.final_path(i).string()},
                          {"object_pose", pose_json(info.object_pose)},
                          {"dark_fraction_in_cone", info.shadow_fraction},
                          {"shadow_fraction", info.shadow_fraction}};
      if (mo.room) {
        if (Status s = view_sink.write(i, run.layers().I); !s) return fail(s.error());
        f["simulated"] = view_sink.final_path(i).string();
      }
      out_frames.push_back(f);
    }
    if (Status s = sink.commit(); !s) return fail(s.error());
    if (!simulate.empty())
      if (Status s = view_sink.commit(); !s) return fail(s.error());

    if (report.json) {
      nlohmann::json p = {{"file", projector},
                          {"width", pr->camera.width},
                          {"height", pr->camera.height},
                          {"position", to_json(pr->light.position)},
                          {"direction", to_json(pr->light.direction)},
                          {"cone_deg", pr->light.cone_half_angle_deg.value_or(0.0)},
                          {"pixels_in_cone", in_cone}};
      nlohmann::json j = {{"projector", p},
                          {"output", sink.several() ? sink.dir().string() : out.output},
                          {"frames_written", frames},
                          {"frames", out_frames}};
      if (!simulate.empty()) {
        j["simulate"] = view_sink.several() ? view_sink.dir().string() : simulate;
        j["room"] = room.empty() ? std::string("sample scene (embedded)") : room;
      }
      print_json(j);
    } else if (!sink.several()) {
      std::printf("wrote %s (%dx%d projector frame, %.1f%% of the cone dark)\n", out.output.c_str(),
                  pr->camera.width, pr->camera.height,
                  100.0 * out_frames[0]["dark_fraction_in_cone"].get<double>());
      if (!simulate.empty()) std::printf("simulated view: %s\n", simulate.c_str());
    } else {
      std::printf("wrote %d frames to %s/ (frame_0000.png ... frame_%04d.png)\n", frames,
                  sink.dir().string().c_str(), frames - 1);
      if (!simulate.empty())
        std::printf("simulated views: %s/ (frame_0000.png ... frame_%04d.png)\n",
                    view_sink.dir().string().c_str(), frames - 1);
    }
    return kExitOk;
  }
};

}  // namespace

void add_rv(CLI::App& root, std::vector<Subcommand>* out) {
  auto cmd = std::make_shared<RvCommand>();
  CLI::App* app = root.add_subcommand("rv",
                                      "RV mode: a real object's shadow in the virtual world "
                                      "(rigid: a measured mesh; non-rigid: filmed frames)");
  app->add_option("--world", cmd->world,
                  "Virtual world (vlight.scene JSON); its camera is the viewpoint "
                  "(default: the embedded sample scene)");
  app->add_option("--ambient-level", cmd->ambient_level,
                  "Radiance of the world's ambient light (the A layer; default: the world's "
                  "ambient_level, 0.05)")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1e6));
  cmd->model.add(app, "RV rigid: the real object's measured mesh (OBJ)");
  auto* camera = app->add_option("--camera", cmd->camera,
                                 "RV non-rigid: the frames filmed from the light: a "
                                 "folder of images, a video file or a camera device (0, 1, ...)")
                     ->excludes(cmd->model.model_opt);
  // The options of RV non-rigid alone need --camera; --camera needs its intrinsics.
  auto* intrinsics = app->add_option("--intrinsics", cmd->intrinsics,
                                     "RV non-rigid: the light camera's intrinsics (JSON)")
                         ->needs(camera);
  camera->needs(intrinsics);
  app->add_option("--t1", cmd->shadow.t1, "Eq. 2: brightness below which a pixel is fully shadowed")
      ->check(finite_number())
      ->capture_default_str()
      ->needs(camera);
  app->add_option("--t2", cmd->shadow.t2, "Eq. 2: brightness above which a pixel is lit")
      ->check(finite_number())
      ->capture_default_str()
      ->needs(camera);
  app->add_option("--m0", cmd->shadow.m0,
                  "Shadow factor of a full shadow (Eq. 2's M0; also the rigid silhouette's)")
      ->check(finite_number())
      ->capture_default_str();
  app->add_flag("--check-bright", cmd->check_bright,
                "RV non-rigid: report how much of each filmed frame is dark (the bright-screen "
                "assumption)")
      ->needs(camera);
  app->add_option("--max-frames", cmd->max_frames,
                  "RV non-rigid: stop after N filmed frames (a camera device needs it)")
      ->check(CLI::Range(1, 1000000))
      ->needs(camera);
  cmd->pose.add(app, "Light position X,Y,Z (m, rig frame)",
                "Light direction X,Y,Z (default: towards the world's object centre)",
                "Cone half-angle in degrees, (0, 90); none = omnidirectional");
  app->add_option("--ambient", cmd->shadow.ambient_t,
                  "t of Eq. 1: I = (1 - t) M K S + t A, in [0, 1]")
      ->check(finite_number())
      ->capture_default_str();
  app->add_option("--shadow-size", cmd->shadow.shadow_size,
                  "Pixels per side of the light's shadow image")
      ->capture_default_str();
  app->add_flag("--layers", cmd->layers,
                "Write one multi-layer EXR with the layers S, M, K, A and I (one frame)");
  cmd->report.add(app, "Print a JSON report on stdout", false);
  cmd->out.add(app, "OUT.png / OUT.exr (one frame), or a directory (several)");
  out->push_back({app, [cmd]() { return cmd->run(); }});
}

void add_vr(CLI::App& root, std::vector<Subcommand>* out) {
  auto cmd = std::make_shared<VrCommand>();
  CLI::App* app = root.add_subcommand(
      "vr", "VR mode: the projector frame that casts a virtual object's shadow into a real room");
  cmd->model.add(app, "The virtual object's mesh (OBJ)");
  app->add_option("--projector", cmd->projector, "The projector: intrinsics, pose and cone (JSON)")
      ->required();
  app->add_option("--soft-edge", cmd->soft_edge,
                  "Soften the silhouette's edge over PX projector pixels")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 512.0))
      ->capture_default_str();
  cmd->out.add(app,
               "FRAME.png / FRAME.exr, the projector's frame in its own pixels (a directory "
               "with several poses)");
  // The room's options need --simulate.
  auto* simulate =
      app->add_option(
             "--simulate", cmd->simulate,
             "Also write VIEW.png / VIEW.exr: the room lit by the frame, seen from the room's "
             "camera (a directory with several poses)")
          ->check(outside_packages(/*not_a_package=*/true));
  app->add_option("--room", cmd->room,
                  "The room (vlight.scene JSON; default: the embedded sample scene)")
      ->needs(simulate);
  app->add_option("--ambient", cmd->ambient_t, "t of Eq. 1 for the simulated view, in [0, 1]")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str()
      ->needs(simulate);
  app->add_option("--ambient-level", cmd->ambient_level,
                  "Radiance of the room's ambient light (default: the room's ambient_level, 0.05)")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1e6))
      ->needs(simulate);
  cmd->report.add(app, "Print a JSON report on stdout", false);
  out->push_back({app, [cmd]() { return cmd->run(); }});
}

}  // namespace vlight::cli
