// The geometry-based shadow modes (vlight::modes):
// vlight rv --model MESH.obj (--model-pose POSES.csv | --model-at ...) (--pos ... | --path ...) -o OUT
//                                                          RV rigid: a measured real object's shadow
// vlight rv --camera FRAMES --intrinsics CAM.json (--pos ... | --path ...) -o OUT
//                                                          RV non-rigid: Eq. 2 on filmed frames
// vlight vr --model MESH.obj (--model-pose ... | --model-at ...) --projector PROJ.json -o FRAME.png
//           [--simulate VIEW.png --room ROOM.json]         VR: the projector's frame (and its room)
// One frame -> OUT.png / OUT.exr; several -> OUT is a directory of frame_NNNN.png, staged and
// moved into place when every frame is written (as render --path).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <optional>

#include <unistd.h>

#include "cli_common.h"
#include "vlight/interop/layers_exr.h"
#include "vlight/lightfield/compositor.h"
#include "vlight/lightfield/pose_path.h"
#include "vlight/lightfield/shadow.h"
#include "vlight/lightfield/spot.h"
#include "vlight/modes/modes.h"
#include "vlight/modes/runner.h"

namespace vlight::cli {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

namespace {

bool has_ext(const std::string& file, const char* lower) {
  std::string ext = fs::path(file).extension().string();
  for (char& c : ext) c = char(std::tolower(static_cast<unsigned char>(c)));
  return ext == lower;
}
bool image_ext(const std::string& file) { return has_ext(file, ".png") || has_ext(file, ".exr"); }

// "A,B,C" or "A,B,C,D,E,F" -> finite numbers, or UsageError naming the option.
std::vector<double> parse_numbers(const std::string& option, const std::string& text, const char* expect) {
  std::vector<double> v;
  const char* p = text.c_str();
  while (true) {
    char* end = nullptr;
    const double x = std::strtod(p, &end);
    if (end == p || !std::isfinite(x)) break;
    v.push_back(x);
    p = end;
    if (*p != ',') break;
    ++p;
  }
  if (*p != '\0' || v.empty()) throw UsageError{option + ": expected " + expect + ", got '" + text + "'"};
  return v;
}

// A run's frames: one image file, or several frames as frame_NNNN.png in a directory. The
// frames are written into a staging directory beside it and moved in only when all of them
// are written: a failure leaves the output directory as it was (as render --path).
class FrameSink {
 public:
  FrameSink(std::string option, std::string output) : option_(std::move(option)), output_(std::move(output)) {}
  FrameSink(const FrameSink&) = delete;
  FrameSink& operator=(const FrameSink&) = delete;
  ~FrameSink() {
    std::error_code ec;
    if (!staging_.empty()) fs::remove_all(staging_, ec);
  }

  // The command line against the frame count (exit 2): one frame -> .png / .exr (.exr only for
  // --layers); several -> a directory.
  void check(int frames, bool layers) {
    several_ = frames != 1;
    if (!several_) {
      if (!image_ext(output_)) throw UsageError{option_ + ": '" + output_ + "' must end in .png or .exr (one frame)"};
      if (layers && !has_ext(output_, ".exr"))
        throw UsageError{"--layers: the output must be an OpenEXR file (.exr)"};
      return;
    }
    const std::string count = frames > 0 ? std::to_string(frames) + " frames" : "several frames";
    if (layers) throw UsageError{"--layers writes one frame; this run has " + count};
    if (image_ext(output_))
      throw UsageError{option_ + ": " + count + " go into a directory, but '" + output_ + "' names an image file"};
  }
  bool several() const { return several_; }
  fs::path dir() const {
    fs::path d = fs::path(output_).lexically_normal();
    if (d.filename().empty()) d = d.parent_path();
    return d;
  }

  Status open() {
    if (!several_) return {};
    const fs::path d = dir();
    std::error_code ec;
    if (fs::exists(d, ec) && !fs::is_directory(d, ec)) return Error{output_ + ": exists and is not a directory"};
    staging_ = (d.has_parent_path() ? d.parent_path() : fs::path(".")) /
               ("." + d.filename().string() + ".tmp-" + std::to_string(::getpid()));
    fs::remove_all(staging_, ec);
    fs::create_directories(staging_, ec);
    if (ec) return Error{staging_.string() + ": cannot be created: " + ec.message()};
    return {};
  }
  static std::string frame_name(int i) {
    char name[64];
    std::snprintf(name, sizeof(name), "frame_%04d.png", i);
    return name;
  }
  fs::path write_path(int i) const { return several_ ? staging_ / frame_name(i) : fs::path(output_); }
  fs::path final_path(int i) const { return several_ ? dir() / frame_name(i) : fs::path(output_); }

  Status commit() {
    if (!several_) return {};
    const fs::path d = dir();
    std::error_code ec;
    fs::create_directories(d, ec);
    if (ec || !fs::is_directory(d))
      return Error{output_ + ": cannot create the output directory" + (ec ? ": " + ec.message() : "")};
    for (const auto& e : fs::directory_iterator(staging_)) {
      fs::rename(e.path(), d / e.path().filename(), ec);
      if (ec) return Error{(d / e.path().filename()).string() + ": cannot be moved into place: " + ec.message()};
    }
    return {};
  }

 private:
  std::string option_, output_;
  bool several_ = false;
  fs::path staging_;
};

// PNG display-referred through the display transform (created on first use, so that EXR
// output does not depend on $OCIO), EXR scene-linear.
class FrameWriter {
 public:
  Status write(const fs::path& file, const Image& frame) {
    if (has_ext(file.string(), ".exr")) return write_exr(file, frame);
    if (!display_) {
      auto d = DisplayTransform::create();
      if (!d) return d.error();
      display_.emplace(std::move(*d));
    }
    std::vector<uint8_t> bytes;
    display_->to_srgb8(frame, &bytes);
    return write_png8(file, frame.width, frame.height, 3, bytes);
  }

 private:
  std::optional<DisplayTransform> display_;
};

// The real (RV) or virtual (VR) object: a mesh and its poses.
struct ModelOptions {
  std::string model, pose_file, at;
  double scale = 1.0;
  CLI::Option* scale_opt = nullptr;

  void add(CLI::App* app, const char* what) {
    app->add_option("--model", model, what);
    scale_opt = app->add_option("--model-scale", scale, "The mesh's units in metres (uniform scale)")
                    ->check(finite_number())->check(CLI::Range(1e-9, 1e9))->capture_default_str();
    app->add_option("--model-pose", pose_file, "Object poses CSV: px,py,pz,rx_deg,ry_deg,rz_deg per row");
    app->add_option("--model-at", at, "One object pose: px,py,pz[,rx_deg,ry_deg,rz_deg]");
  }
  // Usage checks (exit 2); `required`: --model must be given.
  void check(bool required) const {
    if (model.empty()) {
      if (required) throw UsageError{"--model: the virtual object's mesh (OBJ) is required"};
      if (!pose_file.empty()) throw UsageError{"--model-pose goes with --model"};
      if (!at.empty()) throw UsageError{"--model-at goes with --model"};
      if (scale_opt->count() > 0) throw UsageError{"--model-scale goes with --model"};
      return;
    }
    if (pose_file.empty() == at.empty())
      throw UsageError{"--model: give the object's pose with either --model-pose POSES.csv or --model-at px,py,pz[,rx,ry,rz]"};
    if (!at.empty()) parse_at();
  }
  modes::ObjectPose parse_at() const {
    const std::vector<double> v = parse_numbers("--model-at", at, "px,py,pz or px,py,pz,rx,ry,rz (finite numbers)");
    if (v.size() != 3 && v.size() != 6)
      throw UsageError{"--model-at: expected px,py,pz or px,py,pz,rx,ry,rz, got '" + at + "'"};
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
  std::string world, camera, intrinsics, pos, dir, path, output;
  ModelOptions model;
  std::optional<double> cone_deg;
  double ambient_level = -1;  // < 0: the world's ambient_level
  modes::ShadowOptions shadow;
  int max_frames = 0;  // 0 = all
  bool check_bright = false, layers = false, json = false;
  CLI::Option *t1_opt = nullptr, *t2_opt = nullptr, *max_frames_opt = nullptr;

  int run() {
    // The command line first (exit 2), then the data (exit 1).
    const bool rigid = !model.model.empty();
    if (rigid == !camera.empty())
      throw UsageError{"give exactly one of --model MESH.obj (RV rigid) or --camera FRAMES (RV non-rigid)"};
    model.check(false);
    if (rigid) {
      if (!intrinsics.empty()) throw UsageError{"--intrinsics goes with --camera (RV non-rigid)"};
      if (t1_opt->count() > 0) throw UsageError{"--t1 goes with --camera (RV non-rigid)"};
      if (t2_opt->count() > 0) throw UsageError{"--t2 goes with --camera (RV non-rigid)"};
      if (check_bright) throw UsageError{"--check-bright goes with --camera (RV non-rigid)"};
      if (max_frames_opt->count() > 0) throw UsageError{"--max-frames goes with --camera (RV non-rigid)"};
    } else if (intrinsics.empty()) {
      throw UsageError{"--camera: give the light camera's --intrinsics CAM.json"};
    }
    if (Status s = shadow.check(); !s) throw UsageError{s.message()};
    if (path.empty() == pos.empty()) throw UsageError{"give either --pos (one light pose) or --path (a pose CSV)"};
    std::optional<glm::dvec3> position, direction;
    if (!pos.empty()) {
      position = parse_vec3("--pos", pos);
      if (!dir.empty()) direction = parse_vec3("--dir", dir);
    } else if (!dir.empty()) {
      throw UsageError{"--dir goes with --pos (a path gives each pose's direction)"};
    }
    if (direction && !(glm::length(*direction) > 0)) throw UsageError{"--dir: zero-length direction"};

    const bool device = !camera.empty() && camera.size() < 4 &&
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
    auto runner = modes::ModeRunner::open(mo);
    if (!runner) return fail(runner.error());
    modes::ModeRunner& run = **runner;
    // The light's poses (aimed at the world's object centre by default).
    std::vector<VirtualLight> lights;
    if (position) {
      VirtualLight l;
      l.position = *position;
      l.direction = direction ? *direction : run.scene().object_center - *position;
      if (!(glm::length(l.direction) > 0))
        throw UsageError{"--pos: the light sits at the scene's object_center; give --dir"};
      l.cone_half_angle_deg = cone_deg;
      lights.push_back(l);
    } else {
      auto p = read_pose_path(path, cone_deg);
      if (!p) return fail(p.error());
      if (p->empty()) return fail(path + ": no poses");
      lights = std::move(*p);
    }
    int frames = 0;  // -1: not known (a video or a device)
    if (rigid) {
      frames = int(std::max(lights.size(), mo.poses.size()));
    } else {
      frames = run.frame_count();
      if (max_frames > 0) frames = frames < 0 ? (max_frames == 1 ? 1 : -1) : std::min(frames, max_frames);
    }
    FrameSink sink("-o", output);
    sink.check(frames, layers);
    if (Status s = sink.open(); !s) return fail(s.error());

    FrameWriter writer;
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
        if (Status s = interop::write_layers_exr(output, L); !s) return fail(s.error());
      } else if (Status s = writer.write(sink.write_path(i), L.I); !s) {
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
      std::fprintf(stderr, "vlight: dark fraction of the filmed frames (luma < t1 = %g): mean %.3f, largest %.3f (frame %d)\n",
                   double(shadow.t1), dark_mean, dark_max, dark_worst);
      if (dark_max > 0.5)
        std::fprintf(stderr, "vlight: warning: the bright-screen assumption looks violated: %.0f%% of frame %d is darker "
                     "than t1 (more than half the frame is dark)\n", 100 * dark_max, dark_worst);
    }
    if (json) {
      nlohmann::json j = {{"mode", rigid ? "rigid" : "filmed"},
                          {"world", world.empty() ? std::string("sample scene (embedded)") : world},
                          {"world_path", run.world().planes_only() ? "planes" : "ray traced"},
                          {"output", sink.several() ? sink.dir().string() : output},
                          {"frames_written", n},
                          {"frames", out_frames}};
      if (check_bright)
        j["bright_check"] = {{"t1", shadow.t1}, {"mean_dark_fraction", dark_mean}, {"max_dark_fraction", dark_max},
                             {"worst_frame", dark_worst}, {"violated", dark_max > 0.5}};
      print_json(j);
    } else if (!sink.several()) {
      std::printf("wrote %s (%s, %.1f%% of the view in shadow)\n", output.c_str(), rigid ? "rigid" : "filmed",
                  100.0 * out_frames[0]["shadow_fraction"].get<double>());
    } else {
      std::printf("wrote %d frames to %s/ (frame_0000.png ... frame_%04d.png)\n", n, sink.dir().string().c_str(), n - 1);
    }
    return kExitOk;
  }
};

// ---------------------------------------------------------------------------------------------

struct VrCommand {
  std::string projector, output, simulate, room;
  ModelOptions model;
  double soft_edge = 0.0, ambient_t = lightfield::kDefaultAmbientT, ambient_level = -1;  // < 0: the room's ambient_level
  bool json = false;
  CLI::Option *room_opt = nullptr, *ambient_opt = nullptr, *level_opt = nullptr;

  int run() {
    model.check(true);
    if (simulate.empty()) {
      if (room_opt->count() > 0) throw UsageError{"--room goes with --simulate"};
      if (ambient_opt->count() > 0) throw UsageError{"--ambient goes with --simulate"};
      if (level_opt->count() > 0) throw UsageError{"--ambient-level goes with --simulate"};
    } else if (fs::path(simulate).lexically_normal() == fs::path(output).lexically_normal()) {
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
    FrameSink sink("-o", output), view_sink("--simulate", simulate);
    sink.check(frames, false);
    if (!simulate.empty()) view_sink.check(frames, false);
    auto runner = modes::ModeRunner::open(mo);
    if (!runner) return fail(runner.error());
    modes::ModeRunner& run = **runner;
    const modes::Projector* pr = run.projector();
    if (Status s = sink.open(); !s) return fail(s.error());
    if (!simulate.empty())
      if (Status s = view_sink.open(); !s) return fail(s.error());

    FrameWriter writer;
    nlohmann::json out_frames = nlohmann::json::array();
    int64_t in_cone = 0;
    for (int i = 0; i < frames; ++i) {
      run.advance_pose();
      modes::ModeFrame info;
      if (auto ok = run.step(pr->light, &info, mo.room); !ok) return fail(ok.error());
      if (Status s = writer.write(sink.write_path(i), run.frame()); !s) return fail(s.error());
      in_cone = info.pixels_counted;
      nlohmann::json f = {{"file", sink.final_path(i).string()}, {"object_pose", pose_json(info.object_pose)},
                          {"dark_fraction_in_cone", info.shadow_fraction},
                          {"shadow_fraction", info.shadow_fraction}};
      if (mo.room) {
        if (Status s = writer.write(view_sink.write_path(i), run.layers().I); !s) return fail(s.error());
        f["simulated"] = view_sink.final_path(i).string();
      }
      out_frames.push_back(f);
    }
    if (Status s = sink.commit(); !s) return fail(s.error());
    if (!simulate.empty())
      if (Status s = view_sink.commit(); !s) return fail(s.error());

    if (json) {
      nlohmann::json p = {{"file", projector},
                          {"width", pr->camera.width},
                          {"height", pr->camera.height},
                          {"position", to_json(pr->light.position)},
                          {"direction", to_json(pr->light.direction)},
                          {"cone_deg", pr->light.cone_half_angle_deg.value_or(0.0)},
                          {"pixels_in_cone", in_cone}};
      nlohmann::json j = {{"projector", p},
                          {"output", sink.several() ? sink.dir().string() : output},
                          {"frames_written", frames},
                          {"frames", out_frames}};
      if (!simulate.empty()) {
        j["simulate"] = view_sink.several() ? view_sink.dir().string() : simulate;
        j["room"] = room.empty() ? std::string("sample scene (embedded)") : room;
      }
      print_json(j);
    } else if (!sink.several()) {
      std::printf("wrote %s (%dx%d projector frame, %.1f%% of the cone dark)\n", output.c_str(), pr->camera.width,
                  pr->camera.height, 100.0 * out_frames[0]["dark_fraction_in_cone"].get<double>());
      if (!simulate.empty()) std::printf("simulated view: %s\n", simulate.c_str());
    } else {
      std::printf("wrote %d frames to %s/ (frame_0000.png ... frame_%04d.png)\n", frames, sink.dir().string().c_str(),
                  frames - 1);
      if (!simulate.empty())
        std::printf("simulated views: %s/ (frame_0000.png ... frame_%04d.png)\n", view_sink.dir().string().c_str(),
                    frames - 1);
    }
    return kExitOk;
  }
};

}  // namespace

void add_rv(CLI::App& root, std::vector<Subcommand>* out) {
  auto cmd = std::make_shared<RvCommand>();
  CLI::App* app = root.add_subcommand(
      "rv", "RV mode: a real object's shadow in the virtual world (rigid: a measured mesh; non-rigid: filmed frames)");
  app->add_option("--world", cmd->world, "Virtual world (vlight.scene JSON); its camera is the viewpoint "
                                         "(default: the embedded sample scene)");
  app->add_option("--ambient-level", cmd->ambient_level,
                  "Radiance of the world's ambient light (the A layer; default: the world's ambient_level, 0.05)")
      ->check(finite_number())->check(CLI::Range(0.0, 1e6));
  cmd->model.add(app, "RV rigid: the real object's measured mesh (OBJ)");
  app->add_option("--camera", cmd->camera, "RV non-rigid: the frames filmed from the light: a folder of "
                                           "images, a video file or a camera device (0, 1, ...)");
  app->add_option("--intrinsics", cmd->intrinsics, "RV non-rigid: the light camera's intrinsics (JSON)");
  cmd->t1_opt = app->add_option("--t1", cmd->shadow.t1, "Eq. 2: brightness below which a pixel is fully shadowed")
                    ->check(finite_number())->capture_default_str();
  cmd->t2_opt = app->add_option("--t2", cmd->shadow.t2, "Eq. 2: brightness above which a pixel is lit")
                    ->check(finite_number())->capture_default_str();
  app->add_option("--m0", cmd->shadow.m0, "Shadow factor of a full shadow (Eq. 2's M0; also the rigid silhouette's)")
      ->check(finite_number())->capture_default_str();
  app->add_flag("--check-bright", cmd->check_bright,
                "RV non-rigid: report how much of each filmed frame is dark (the bright-screen assumption)");
  cmd->max_frames_opt = app->add_option("--max-frames", cmd->max_frames,
                                        "RV non-rigid: stop after N filmed frames (a camera device needs it)")
                            ->check(CLI::Range(1, 1000000));
  app->add_option("--pos", cmd->pos, "Light position X,Y,Z (m, rig frame)");
  app->add_option("--dir", cmd->dir, "Light direction X,Y,Z (default: towards the world's object centre)");
  app->add_option("--cone", cmd->cone_deg, "Cone half-angle in degrees, (0, 90); none = omnidirectional")
      ->check(finite_number())->check(CLI::Range(1e-6, 89.999));
  app->add_option("--path", cmd->path, "Light pose CSV: px,py,pz,dx,dy,dz[,cone_deg] per row");
  app->add_option("--ambient", cmd->shadow.ambient_t, "t of Eq. 1: I = (1 - t) M K S + t A, in [0, 1]")
      ->check(finite_number())->capture_default_str();
  app->add_option("--shadow-size", cmd->shadow.shadow_size, "Pixels per side of the light's shadow image")
      ->capture_default_str();
  app->add_flag("--layers", cmd->layers, "Write one multi-layer EXR with the layers S, M, K, A and I (one frame)");
  app->add_flag("--json", cmd->json, "Print a JSON report on stdout");
  app->add_option("-o,--output", cmd->output, "OUT.png / OUT.exr (one frame), or a directory (several)")
      ->required();
  out->push_back({app, [cmd]() { return cmd->run(); }});
}

void add_vr(CLI::App& root, std::vector<Subcommand>* out) {
  auto cmd = std::make_shared<VrCommand>();
  CLI::App* app = root.add_subcommand(
      "vr", "VR mode: the projector frame that casts a virtual object's shadow into a real room");
  cmd->model.add(app, "The virtual object's mesh (OBJ)");
  app->add_option("--projector", cmd->projector, "The projector: intrinsics, pose and cone (JSON)")->required();
  app->add_option("--soft-edge", cmd->soft_edge, "Soften the silhouette's edge over PX projector pixels")
      ->check(finite_number())->check(CLI::Range(0.0, 512.0))->capture_default_str();
  app->add_option("-o,--output", cmd->output,
                  "FRAME.png / FRAME.exr, the projector's frame in its own pixels (a directory with several poses)")
      ->required();
  app->add_option("--simulate", cmd->simulate,
                  "Also write VIEW.png / VIEW.exr: the room lit by the frame, seen from the room's camera "
                  "(a directory with several poses)");
  cmd->room_opt = app->add_option("--room", cmd->room, "The room (vlight.scene JSON; default: the embedded sample scene)");
  cmd->ambient_opt = app->add_option("--ambient", cmd->ambient_t, "t of Eq. 1 for the simulated view, in [0, 1]")
                         ->check(finite_number())->check(CLI::Range(0.0, 1.0))->capture_default_str();
  cmd->level_opt = app->add_option("--ambient-level", cmd->ambient_level,
                                   "Radiance of the room's ambient light (default: the room's ambient_level, 0.05)")
                       ->check(finite_number())->check(CLI::Range(0.0, 1e6));
  app->add_flag("--json", cmd->json, "Print a JSON report on stdout");
  out->push_back({app, [cmd]() { return cmd->run(); }});
}

}  // namespace vlight::cli
