// vlight view PKG [--methods M,...] [--osc PORT] [--path P.csv] [--record R.csv]
//             | --mode rv|vr [--world W.json] --model M.obj | --camera FRAMES ...
//                 [--screenshot F.png --frames N] [--json]
#include <cstdio>

#include "cli_common.h"
#include "vlight/lightfield/light_grid.h"
#include "vlight/lightfield/methods.h"
#include "vlight/viewer/window.h"

namespace vlight::cli {
namespace {

nlohmann::json last_json(const viewer::FrameReport& r) {
  nlohmann::json w = nlohmann::json::array();
  for (int i = 0; i < r.info.weights.count; ++i)
    w.push_back({{"light", r.light_ids[i]}, {"weight", r.info.weights.items[i].weight}});
  nlohmann::json j = {{"frame", r.frame},
                      {"rendered", r.rendered},
                      {"method", r.method},
                      {"pose_source", r.pose_source},
                      {"position", to_json(r.light.position)},
                      {"direction", to_json(r.light.direction)},
                      {"ambient_t", r.ambient_t},
                      {"status", lightfield::to_string(r.info.query.status)},
                      {"weights", w},
                      {"loaded", r.loaded},
                      {"total", r.total},
                      {"stand_ins", r.info.stand_ins.size()},
                      {"frames_with_stand_ins", r.frames_with_stand_ins},
                      {"render_ms", r.render_ms}};
  j["cone_deg"] =
      r.light.cone_half_angle_deg ? nlohmann::json(*r.light.cone_half_angle_deg) : nlohmann::json();
  if (r.osc_port >= 0)
    j["osc"] = {{"port", r.osc_port}, {"good", r.osc_good}, {"malformed", r.osc_malformed}};
  if (!r.method_error.empty()) j["method_error"] = r.method_error;
  if (r.total == 0) {  // rv / vr
    j["object_position"] = to_json(r.object_position);
    j["object_rotation_deg"] = to_json(r.object_rotation_deg);
    j["shadow_fraction"] = r.shadow_fraction;
    if (r.method == "rv filmed") j["dark_fraction"] = r.dark_fraction;
  }
  if (!r.load_error.empty()) j["load_error"] = r.load_error;
  return j;
}

struct ViewCommand {
  viewer::ViewerOptions o;
  PoseOptions pose;
  std::string model_at;
  std::vector<std::string> methods;
  bool no_cone = false, preload = false, no_overlay = false;
  double cache_mb = -1;
  ReportOptions report;

  int run() {
    o.cone_deg = pose.cone_deg;       // none: omnidirectional, as `vlight render` without --cone
    o.path_cone_deg = pose.cone_deg;  // path rows without a cone: as `vlight render --path`
    o.position = pose.position();
    o.direction = pose.direction();
    o.path = pose.path;
    if (!model_at.empty()) {  // px,py,pz[,rx,ry,rz]
      const std::vector<double> v = parse_object_pose("--model-at", model_at);
      o.model_position = glm::dvec3(v[0], v[1], v[2]);
      if (v.size() == 6) o.model_rotation_deg = glm::dvec3(v[3], v[4], v[5]);
    }
    o.methods = methods;
    o.background_loading = !preload;
    o.cache_budget = cache_budget_bytes(cache_mb);
    o.overlay = !no_overlay;
    if (Status s = o.check(); !s) throw UsageError{s.message()};
    auto stats = viewer::run_viewer(o);
    if (!stats) return fail(stats.error());
    if (report.json) {
      print_json({{"frames", stats->frames},
                  {"seconds", stats->seconds},
                  {"fps", stats->fps},
                  {"median_frame_ms", stats->median_frame_ms},
                  {"median_step_ms", stats->median_step_ms},
                  {"median_upload_ms", stats->median_upload_ms},
                  {"median_draw_ms", stats->median_draw_ms},
                  {"window", {stats->window_width, stats->window_height}},
                  {"gl_renderer", stats->gl_renderer},
                  {"gl_version", stats->gl_version},
                  {"last", last_json(stats->last)}});
    }
    return kExitOk;
  }
};

}  // namespace

void add_view(CLI::App& root, std::vector<Subcommand>* out) {
  auto cmd = std::make_shared<ViewCommand>();
  CLI::App* app =
      root.add_subcommand("view", "Relight a package live with a virtual flashlight (a window)");
  app->add_option("package", cmd->o.package,
                  "Package directory (NAME.vlight); none with --mode rv|vr");
  app->add_option("--mode", cmd->o.mode,
                  "vv: relight a package; rv: a real object's shadow in a virtual world "
                  "(--model, or --camera frames); vr: a projector's frame (--model, --projector)")
      ->capture_default_str();
  app->add_option(
      "--world", cmd->o.world,
      "rv / vr: the virtual world or room (vlight.scene JSON; default: the sample scene)");
  app->add_option("--ambient-level", cmd->o.ambient_level,
                  "rv / vr: radiance of the world's ambient light (default: the world's "
                  "ambient_level, 0.05)")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1e6));
  app->add_option("--model", cmd->o.model, "rv rigid / vr: the object's mesh (OBJ)");
  app->add_option("--model-scale", cmd->o.model_scale, "The mesh's units in metres")
      ->check(finite_number())
      ->check(CLI::Range(1e-9, 1e9))
      ->capture_default_str();
  app->add_option("--model-pose", cmd->o.model_pose,
                  "Object poses CSV px,py,pz,rx_deg,ry_deg,rz_deg (looping; "
                  "OSC /vlight/object takes over)");
  app->add_option("--model-at", cmd->model_at,
                  "A fixed object pose px,py,pz[,rx_deg,ry_deg,rz_deg] (default: the "
                  "world's object centre)");
  app->add_option("--camera", cmd->o.camera,
                  "rv non-rigid: frames filmed from the light (folder, video file, device)");
  app->add_option("--intrinsics", cmd->o.intrinsics,
                  "rv non-rigid: the light camera's intrinsics (JSON)");
  app->add_option("--t1", cmd->o.t1, "Eq. 2: brightness below which a filmed pixel is shadow")
      ->capture_default_str();
  app->add_option("--t2", cmd->o.t2, "Eq. 2: brightness above which it is lit")
      ->capture_default_str();
  app->add_option("--m0", cmd->o.m0, "Eq. 2's M0: a full shadow's factor")->capture_default_str();
  app->add_option("--shadow-size", cmd->o.shadow_size,
                  "rv rigid: the light's shadow image, pixels per side")
      ->capture_default_str();
  app->add_option("--projector", cmd->o.projector,
                  "vr: the projector's intrinsics and cone (JSON; its pose is the light's)");
  app->add_option("--soft-edge", cmd->o.soft_edge_px,
                  "vr: soften the silhouette over PX projector pixels")
      ->check(finite_number())
      ->capture_default_str();
  app->add_option(
         "--methods", cmd->methods,
         "Methods the method keys cycle through, first shown first (default: every method below "
         "the package can have, starting at " +
             std::string(lightfield::kDefaultMethod) + "):\n" + lightfield::methods_help())
      ->delimiter(',');
  cmd->pose.add(app, "Start-up light position X,Y,Z (m, rig frame)",
                "Start-up light direction X,Y,Z (default: towards the object)",
                "Start-up cone half-angle, degrees (default: none, omnidirectional as "
                "vlight render; key C turns a 20-degree cone on)",
                "Play a pose CSV (px,py,pz,dx,dy,dz[,cone_deg]), looping");
  app->add_flag("--no-cone", cmd->no_cone, "Start omnidirectional (the default; kept for scripts)")
      ->excludes(cmd->pose.cone_opt);
  app->add_option("--falloff", cmd->o.falloff, "Fraction of the cone over which its edge fades")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app->add_option("--ambient", cmd->o.ambient_t, "Start-up t of Eq. 1, in [0, 1]")
      ->check(finite_number())
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  app->add_option("--osc", cmd->o.osc_port,
                  "Listen for /vlight/light tracker poses on this UDP port (0: any)")
      ->check(CLI::Range(0, 65535));
  app->add_option("--osc-bind", cmd->o.osc_bind, "Address to listen on")->capture_default_str();
  app->add_option("--record", cmd->o.record, "Write the poses shown to this CSV at the end")
      ->check(outside_packages());
  app->add_option("--frames", cmd->o.frames, "Render N frames, then exit (scripted runs)")
      ->check(CLI::Range(1, 100000000));
  auto* screenshot = app->add_option("--screenshot", cmd->o.screenshot,
                                     "With --frames: write the last frame as PNG")
                         ->check(outside_packages());
  app->add_flag("--screenshot-overlay", cmd->o.screenshot_overlay,
                "The screenshot shows the whole window, overlay included")
      ->needs(screenshot);
  app->add_flag("--layers", cmd->o.layers, "Start in the layers view (S, M, K, A, I side by side)");
  app->add_flag("--preload", cmd->preload,
                "Read every image before the first frame (default: in the background)");
  app->add_flag("--no-overlay", cmd->no_overlay, "Start with the overlay hidden (key H)");
  app->add_flag("--vsync", cmd->o.vsync, "Wait for the display's refresh");
  app->add_option("--student-above", cmd->o.student_above_ms,
                  "neural: while the light moves, show the model's student when the teacher's "
                  "frame takes longer than this (ms; -1: never); the teacher once it is still")
      ->capture_default_str();
  add_cache_option(app, &cmd->cache_mb);
  cmd->report.add(app, "At the end, print frame statistics as JSON", false);
  out->push_back({app, [cmd]() { return cmd->run(); }});
}

}  // namespace vlight::cli
