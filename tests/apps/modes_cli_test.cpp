// End-to-end tests of `vlight rv` and `vlight vr` (the geometry-based shadow modes): exit codes,
// one-line errors naming the file, --json reports and the files written. The test data (a UV
// sphere, a one-plane world, a projector, a light camera and filmed frames) is made in code.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "cli_support.h"
#include "vlight/lightfield/image.h"

namespace vlight::test {
namespace {
namespace fs = std::filesystem;
using nlohmann::json;

void spit(const fs::path& p, const std::string& text) {
  std::ofstream out(p, std::ios::binary);
  out << text;
}

int count_lines(const std::string& s) { return int(std::count(s.begin(), s.end(), '\n')); }

// A filmed frame: grey `background` with a disc of `disc` grey (radius in pixels) at (cx, cy).
void write_frame(const fs::path& file, int w, int h, double background, double disc, double cx,
                 double cy, double r) {
  std::vector<uint8_t> px(size_t(w) * h * 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const bool in = std::hypot(x + 0.5 - cx, y + 0.5 - cy) < r;
      const uint8_t v = uint8_t(std::lround(255 * (in ? disc : background)));
      for (int c = 0; c < 3; ++c) px[(size_t(y) * w + x) * 3 + c] = v;
    }
  Status s = lightfield::write_png8(file, w, h, 3, px);
  ASSERT_TRUE(s.ok()) << s.message();
}

class ModesCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    write_sphere_obj(p("sphere.obj"), 0.1, 20, 40);
    spit(p("bad.obj"), "v 0 0 0\nv 1 0 0\nf 1 2 9\n");
    // One large plane facing the camera at z = 2 (a world of planes: no ray tracer).
    spit(p("world.json"), R"({
  "format": "vlight.scene", "version": 1,
  "camera": {"width": 160, "height": 120, "fov_y_deg": 40.0},
  "object_center": [0.0, 0.0, 2.0],
  "materials": [{"name": "screen", "albedo": [0.8, 0.8, 0.8]}],
  "shapes": [{"type": "plane", "material": "screen", "center": [0.0, 0.0, 2.0],
              "normal": [0.0, 0.0, -1.0], "u_axis": [1.0, 0.0, 0.0], "size": [2.0, 2.0]}]
})");
    spit(p("projector.json"), R"({"width": 64, "height": 48, "fov_y_deg": 40.0,
  "position": [0.0, 0.0, 0.5], "direction": [0.0, 0.0, 1.0], "cone_deg": 25.0})");
    spit(p("intrinsics.json"), R"({"width": 64, "height": 48, "fov_y_deg": 50.0})");
    spit(p("poses.csv"), "px,py,pz,rx_deg,ry_deg,rz_deg\n0,0,1.5,0,0,0\n0.05,0,1.5,0,30,0\n");
    spit(p("nan_poses.csv"), "px,py,pz,rx_deg,ry_deg,rz_deg\n0,nan,1.5,0,0,0\n");
    spit(p("lights.csv"), "0,0,0.5,0,0,1\n0.05,0,0.5,0,0,1\n-0.05,0,0.5,0,0,1\n");
    fs::create_directories(p("frames"));
    write_frame(p("frames/f_000.png"), 64, 48, 0.9, 0.05, 32, 24, 8);
    write_frame(p("frames/f_001.png"), 64, 48, 0.9, 0.05, 36, 24, 8);
    fs::create_directories(p("dark"));
    write_frame(p("dark/f_000.png"), 64, 48, 0.05, 0.9, 32, 24, 10);  // mostly dark
    fs::create_directories(p("mixed"));
    write_frame(p("mixed/f_000.png"), 64, 48, 0.9, 0.05, 32, 24, 8);
    write_frame(p("mixed/f_001.png"), 32, 24, 0.9, 0.05, 16, 12, 4);  // the wrong size
    fs::create_directories(p("empty"));
  }
  static void TearDownTestSuite() { delete dir_; }
  static fs::path p(const std::string& s) { return *dir_ / s; }
  static std::string ps(const std::string& s) { return p(s).string(); }
  // RV rigid with the sphere at z = 1.5 between the light and the plane.
  static std::string rigid(const std::string& rest) {
    return "rv --world " + ps("world.json") + " --model " + ps("sphere.obj") +
           " --shadow-size 128 " + rest;
  }
  static std::string filmed(const std::string& rest) {
    return "rv --world " + ps("world.json") + " --intrinsics " + ps("intrinsics.json") +
           " --shadow-size 128 " + rest;
  }
  static std::string vr(const std::string& rest) {
    return "vr --model " + ps("sphere.obj") + " --projector " + ps("projector.json") + " " + rest;
  }
  static void expect_image(const fs::path& file, int w, int h, const std::string& format) {
    auto hd = lightfield::read_image_header(file);
    ASSERT_TRUE(hd.ok()) << file << ": " << hd.message();
    EXPECT_EQ(hd->width, w) << file;
    EXPECT_EQ(hd->height, h) << file;
    EXPECT_EQ(hd->format, format) << file;
  }
  static void expect_no_staging() {
    for (const auto& e : fs::directory_iterator(dir_->path()))
      EXPECT_EQ(e.path().filename().string().find(".vlight-tmp-"), std::string::npos) << e.path();
  }
  static TempDir* dir_;
};
TempDir* ModesCli::dir_ = nullptr;

TEST_F(ModesCli, Help) {
  for (const char* sub : {"rv", "vr"}) {
    CliRun r = vlight(std::string(sub) + " --help");
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_NE(r.out.find("--model"), std::string::npos) << r.out;
  }
  EXPECT_NE(vlight("rv --help").out.find("--check-bright"), std::string::npos);
  EXPECT_NE(vlight("vr --help").out.find("--projector"), std::string::npos);
}

TEST_F(ModesCli, RigidShadowFallsOnThePlane) {
  CliRun r = vlight(rigid("--model-at 0,0,1.5 --pos 0,0,0.5 --json -o " + ps("rigid.png")));
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["mode"], "rigid");
  EXPECT_EQ(j["world_path"], "planes");
  EXPECT_EQ(j["frames_written"], 1);
  ASSERT_EQ(j["frames"].size(), 1u);
  // The sphere (r 0.1 at 1 m from the light) casts a disc of r ~0.15 m on the plane 1.5 m away:
  // about 2.5% of the view's 1.94 x 1.46 m.
  const double f = j["frames"][0]["shadow_fraction"];
  EXPECT_GT(f, 0.01);
  EXPECT_LT(f, 0.06);
  EXPECT_EQ(j["frames"][0]["file"], ps("rigid.png"));
  expect_image(p("rigid.png"), 160, 120, "png");
}

TEST_F(ModesCli, RigidShadowMissesThePlaneFromTheSide) {
  CliRun r = vlight(rigid("--model-at 0,0,1.5 --pos 3,0,1.5 --json -o " + ps("side.exr")));
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_NEAR(j["frames"][0]["shadow_fraction"].get<double>(), 0.0, 1e-3);
  expect_image(p("side.exr"), 160, 120, "openexr");
}

TEST_F(ModesCli, RigidLayersAndPlainOutput) {
  CliRun r =
      vlight(rigid("--model-at 0,0,1.5 --pos 0,0,0.5 --cone 30 --layers -o " + ps("layers.exr")));
  ASSERT_EQ(r.status, 0) << r.err;
  auto h = lightfield::read_image_header(p("layers.exr"));
  ASSERT_TRUE(h.ok()) << h.message();
  EXPECT_EQ(h->channels, 3 + 1 + 1 + 3 + 3);  // S, M, K, A, I
  EXPECT_EQ(h->width, 160);
  EXPECT_NE(r.out.find("layers.exr"), std::string::npos) << r.out;
}

TEST_F(ModesCli, RigidPathAndPosesGiveOneFramePerPoseInADirectory) {
  CliRun r = vlight(rigid("--model-pose " + ps("poses.csv") + " --path " + ps("lights.csv") +
                          " --json -o " + ps("rigid_seq")));
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["frames_written"], 3);  // the longer list: 3 lights, 2 object poses
  ASSERT_EQ(j["frames"].size(), 3u);
  EXPECT_EQ(j["frames"][2]["object_pose"]["position"][0], 0.0);  // pose 2 mod 2
  EXPECT_EQ(j["frames"][1]["object_pose"]["position"][0], 0.05);
  EXPECT_EQ(j["frames"][2]["light"]["position"][0], -0.05);
  for (int i = 0; i < 3; ++i) {
    const fs::path f = p("rigid_seq/frame_000" + std::to_string(i) + ".png");
    EXPECT_EQ(j["frames"][i]["file"], f.string());
    expect_image(f, 160, 120, "png");
    EXPECT_GT(j["frames"][i]["shadow_fraction"].get<double>(), 0.0);
  }
  expect_no_staging();
  // Several frames go into a directory, never an image file.
  CliRun bad =
      vlight(rigid("--model-pose " + ps("poses.csv") + " --pos 0,0,0.5 -o " + ps("two.png")));
  EXPECT_EQ(bad.status, 2) << bad.err;
  EXPECT_FALSE(fs::exists(p("two.png")));
}

TEST_F(ModesCli, FilmedFramesCastTheirShadow) {
  CliRun r = vlight(filmed("--camera " + ps("frames") + " --pos 0,0,0.5 --check-bright --json -o " +
                           ps("filmed")));
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["mode"], "filmed");
  EXPECT_EQ(j["world_path"], "planes");
  EXPECT_EQ(j["frames_written"], 2);
  const double disc = M_PI * 8 * 8 / (64.0 * 48.0);  // the dark disc's share of a frame
  for (int i = 0; i < 2; ++i) {
    EXPECT_NEAR(j["frames"][i]["dark_fraction"].get<double>(), disc, 0.01);
    EXPECT_GT(j["frames"][i]["shadow_fraction"].get<double>(), 0.01);
    expect_image(p("filmed/frame_000" + std::to_string(i) + ".png"), 160, 120, "png");
  }
  EXPECT_NEAR(j["bright_check"]["mean_dark_fraction"].get<double>(), disc, 0.01);
  EXPECT_EQ(j["bright_check"]["violated"], false);
  EXPECT_NE(r.err.find("dark fraction"), std::string::npos) << r.err;
  EXPECT_EQ(r.err.find("warning"), std::string::npos) << r.err;
  EXPECT_EQ(count_lines(r.err), 1) << r.err;
  expect_no_staging();
}

TEST_F(ModesCli, FilmedLightPathAndOneFrameFile) {
  // One filmed frame (the dark folder): one output file; the path's row 0 lights it.
  CliRun r = vlight(filmed("--camera " + ps("dark") + " --path " + ps("lights.csv") +
                           " --t1 0.1 --t2 0.3 --m0 0.2 -o " + ps("dark.exr")));
  ASSERT_EQ(r.status, 0) << r.err;
  expect_image(p("dark.exr"), 160, 120, "openexr");
  EXPECT_TRUE(r.err.empty()) << r.err;
}

TEST_F(ModesCli, CheckBrightWarnsOnAMostlyDarkFrame) {
  CliRun r = vlight(filmed("--camera " + ps("dark") + " --pos 0,0,0.5 --check-bright --json -o " +
                           ps("darkw.png")));
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_GT(j["bright_check"]["max_dark_fraction"].get<double>(), 0.5);
  EXPECT_EQ(j["bright_check"]["violated"], true);
  EXPECT_NE(r.err.find("warning"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("bright-screen"), std::string::npos) << r.err;
  EXPECT_EQ(count_lines(r.err), 2) << r.err;  // the report and the warning
  expect_image(p("darkw.png"), 160, 120, "png");
}

TEST_F(ModesCli, ProjectorFrameAndSimulatedRoom) {
  CliRun r = vlight(vr("--model-at 0,0,1.5 --soft-edge 3 --json -o " + ps("proj.png") +
                       " --simulate " + ps("view.png") + " --room " + ps("world.json")));
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["frames_written"], 1);
  EXPECT_EQ(j["projector"]["width"], 64);
  EXPECT_EQ(j["projector"]["height"], 48);
  EXPECT_EQ(j["projector"]["cone_deg"], 25.0);
  // The sphere (5.7 degrees across from 1 m) in a 25-degree cone: a few percent of it.
  const double dark = j["frames"][0]["dark_fraction_in_cone"];
  EXPECT_GT(dark, 0.01);
  EXPECT_LT(dark, 0.2);
  expect_image(p("proj.png"), 64, 48, "png");
  expect_image(p("view.png"), 160, 120, "png");
  // The soft edge leaves grey pixels between the silhouette and the lit cone.
  auto img = lightfield::read_image(p("proj.png"));
  ASSERT_TRUE(img.ok()) << img.message();
  int grey = 0;
  for (int y = 20; y < 28; ++y)
    for (int x = 24; x < 40; ++x) grey += img->at(x, y, 0) > 0.05f && img->at(x, y, 0) < 0.95f;
  EXPECT_GT(grey, 0);
}

TEST_F(ModesCli, ProjectorFramesForSeveralPoses) {
  CliRun r = vlight(vr("--model-pose " + ps("poses.csv") + " --json -o " + ps("proj_seq") +
                       " --simulate " + ps("view_seq") + " --room " + ps("world.json") +
                       " --ambient 0.1"));
  ASSERT_EQ(r.status, 0) << r.err;
  json j = json::parse(r.out);
  EXPECT_EQ(j["frames_written"], 2);
  for (int i = 0; i < 2; ++i) {
    expect_image(p("proj_seq/frame_000" + std::to_string(i) + ".png"), 64, 48, "png");
    expect_image(p("view_seq/frame_000" + std::to_string(i) + ".png"), 160, 120, "png");
    EXPECT_EQ(j["frames"][i]["simulated"], ps("view_seq/frame_000" + std::to_string(i) + ".png"));
    EXPECT_GT(j["frames"][i]["dark_fraction_in_cone"].get<double>(), 0.0);
  }
  expect_no_staging();
  // --format, the frame output option render --path has too: scene-linear EXR frames.
  CliRun e = vlight(vr("--model-pose " + ps("poses.csv") + " --format exr -o " + ps("proj_exr")));
  ASSERT_EQ(e.status, 0) << e.err;
  for (int i = 0; i < 2; ++i)
    expect_image(p("proj_exr/frame_000" + std::to_string(i) + ".exr"), 64, 48, "openexr");
}

TEST_F(ModesCli, DataErrorsExitOneWithOneLineNamingTheFile) {
  struct Case {
    std::string args, names;
  };
  const std::string out = ps("err_out.png"), dir = ps("err_dir");
  const std::vector<Case> bad = {
      {"rv --world " + ps("world.json") + " --model " + ps("bad.obj") +
           " --model-at 0,0,1.5 --pos 0,0,0.5 --json -o " + out,
       ps("bad.obj")},
      {"rv --world " + ps("world.json") + " --model " + ps("nosuch.obj") +
           " --model-at 0,0,1.5 --pos 0,0,0.5 --json -o " + out,
       ps("nosuch.obj")},
      {rigid("--model-pose " + ps("nan_poses.csv") + " --pos 0,0,0.5 --json -o " + out),
       ps("nan_poses.csv") + ":2"},
      {rigid("--model-pose " + ps("nosuch.csv") + " --pos 0,0,0.5 --json -o " + out),
       ps("nosuch.csv")},
      {rigid("--model-at 0,0,1.5 --path " + ps("nosuch_path.csv") + " --json -o " + dir),
       ps("nosuch_path.csv")},
      {"rv --world " + ps("nosuch_world.json") + " --model " + ps("sphere.obj") +
           " --model-at 0,0,1.5 --pos 0,0,0.5 -o " + out,
       ps("nosuch_world.json")},
      {filmed("--camera " + ps("empty") + " --pos 0,0,0.5 --json -o " + out), ps("empty")},
      {filmed("--camera " + ps("mixed") + " --pos 0,0,0.5 --json -o " + dir),
       ps("mixed/f_001.png")},
      {"rv --world " + ps("world.json") + " --intrinsics " + ps("nosuch_cam.json") + " --camera " +
           ps("frames") + " --pos 0,0,0.5 --json -o " + dir,
       ps("nosuch_cam.json")},
      {"vr --model " + ps("sphere.obj") + " --projector " + ps("nosuch_proj.json") +
           " --model-at 0,0,1.5 --json -o " + out,
       ps("nosuch_proj.json")},
      {"vr --model " + ps("bad.obj") + " --projector " + ps("projector.json") +
           " --model-at 0,0,1.5 --json -o " + out,
       ps("bad.obj")},
      {vr("--model-pose " + ps("nan_poses.csv") + " --json -o " + dir), ps("nan_poses.csv") + ":2"},
  };
  for (const Case& c : bad) {
    CliRun r = vlight(c.args);
    EXPECT_EQ(r.status, 1) << c.args << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("vlight: error: ", 0), 0u) << c.args << ": " << r.err;
    EXPECT_EQ(count_lines(r.err), 1) << c.args << ": " << r.err;
    EXPECT_NE(r.err.find(c.names), std::string::npos) << c.args << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << c.args << ": " << r.out;
  }
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir));  // the wrong-size frame came second: nothing was moved in
  expect_no_staging();
}

TEST_F(ModesCli, UsageErrorsExitTwoWithOneLine) {
  const std::string w = " --world " + ps("world.json"), m = " --model " + ps("sphere.obj"),
                    c = " --camera " + ps("frames") + " --intrinsics " + ps("intrinsics.json"),
                    o = " -o " + ps("usage.png");
  const std::vector<std::string> bad = {
      "rv" + w + m + c + " --model-at 0,0,1.5 --pos 0,0,0.5" + o,  // both --model and --camera
      "rv" + w + " --pos 0,0,0.5" + o,                             // neither
      "rv" + w + c + " --t1 0.5 --t2 0.4 --pos 0,0,0.5" + o,       // t1 >= t2
      "rv" + w + c + " --t1 0.4 --t2 0.4 --pos 0,0,0.5" + o,
      "rv" + w + c + " --model-pose " + ps("poses.csv") + " --pos 0,0,0.5" +
          o,                                                 // --model-pose without --model
      "rv" + w + c + " --model-at 0,0,1 --pos 0,0,0.5" + o,  // --model-at without --model
      "rv" + w + m + " --pos 0,0,0.5" + o,                   // --model without a pose
      "rv" + w + m + " --model-at 0,0,1.5 --model-pose " + ps("poses.csv") + " --pos 0,0,0.5" + o,
      "rv" + w + m + " --model-at 0,0 --pos 0,0,0.5" + o,  // malformed pose
      "rv" + w + m + " --model-at 0,0,1,nan,0,0 --pos 0,0,0.5" + o,
      "rv" + w + m + " --model-at 0,0,1.5 --intrinsics " + ps("intrinsics.json") +
          " --pos 0,0,0.5" + o,
      "rv" + w + m + " --model-at 0,0,1.5 --t1 0.1 --pos 0,0,0.5" + o,  // --t1 goes with --camera
      "rv" + w + m + " --model-at 0,0,1.5 --check-bright --pos 0,0,0.5" + o,
      "rv" + w + " --camera " + ps("frames") + " --pos 0,0,0.5" + o,  // no intrinsics
      "rv" + w + m + " --model-at 0,0,1.5" + o,                       // no light
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,0.5 --path " + ps("lights.csv") + o,
      "rv" + w + m + " --model-at 0,0,1.5 --path " + ps("lights.csv") + " --dir 0,0,1" + o,
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,2" + o,  // at the object centre: no direction
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,0.5 --dir 0,0,0" + o,
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,0.5 --m0 2" + o,
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,0.5 --ambient 1.5" + o,
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,0.5 --shadow-size 8" + o,
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,0.5 --cone nan" + o,
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,0.5 --layers" + o,  // --layers needs .exr
      "rv" + w + m + " --model-at 0,0,1.5 --pos 0,0,0.5 -o " + ps("usage.jpg"),
      "rv" + w + m + " --model-at 0,0,1.5 --path " + ps("lights.csv") + " --layers -o " +
          ps("usage.exr"),
      "vr --projector " + ps("projector.json") + " --model-at 0,0,1.5" + o,  // no --model
      "vr" + m + " --projector " + ps("projector.json") + o,                 // no pose
      "vr" + m + " --model-at 0,0,1.5" + o,                                  // no projector
      "vr" + m + " --projector " + ps("projector.json") + " --model-at 0,0,1.5 --room " +
          ps("world.json") + o,
      "vr" + m + " --projector " + ps("projector.json") + " --model-at 0,0,1.5 --soft-edge -1" + o,
      "vr" + m + " --projector " + ps("projector.json") + " --model-at 0,0,1.5 --simulate " +
          ps("usage.png") + o,
  };
  for (const std::string& args : bad) {
    CliRun r = vlight(args);
    EXPECT_EQ(r.status, 2) << args << "\n" << r.err;
    EXPECT_EQ(r.err.rfind("vlight: error: ", 0), 0u) << args << ": " << r.err;
    EXPECT_EQ(count_lines(r.err), 1) << args << ": " << r.err;
    EXPECT_TRUE(r.out.empty()) << args;
  }
  EXPECT_FALSE(fs::exists(p("usage.png")));
  EXPECT_FALSE(fs::exists(p("usage.exr")));
}

}  // namespace
}  // namespace vlight::test
