// The viewer's session without a window: where poses come from (start-up pose, path, tracker),
// that a frame is the relighter's frame, recording, methods built on demand (a fit on a thread,
// a method the package cannot have), the layers view, background loading.
#include "vlight/viewer/session.h"

#include <gtest/gtest.h>
#include <lo/lo.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <random>
#include <thread>

#include "../lightfield/lightfield_fixtures.h"
#include "vlight/lightfield/pose_path.h"
#include "vlight/lightfield/reflectance_model.h"
#include "vlight/modes/modes.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
using namespace vlight::viewer;

class SessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    write_test_package(dir_ / "s.vlight", grid_positions(3, 0.1), 24, 16, true);
    options_.package = dir_ / "s.vlight";
    options_.methods = {"knn:4", "delaunay"};
  }
  std::unique_ptr<ViewerSession> open(const ViewerOptions& o) {
    auto s = ViewerSession::open(o);
    EXPECT_TRUE(s.ok()) << (s.ok() ? "" : s.message());
    return s.ok() ? std::move(*s) : nullptr;
  }
  static VirtualLight pose(glm::dvec3 p, double cone) {
    VirtualLight l;
    l.position = p;
    l.direction = glm::normalize(glm::dvec3(0, 0, 1) - p);
    l.cone_half_angle_deg = cone;
    return l;
  }
  TempDir dir_;
  ViewerOptions options_;
};

TEST_F(SessionTest, OptionsCheckNamesTheOption) {
  auto bad = [&](auto change, const std::string& option) {
    ViewerOptions o = options_;
    change(o);
    Status s = o.check();
    ASSERT_FALSE(s.ok()) << option;
    EXPECT_EQ(s.message().rfind(option, 0), 0u) << s.message();
  };
  bad([](ViewerOptions& o) { o.cone_deg = 95.0; }, "--cone");
  bad([](ViewerOptions& o) { o.ambient_t = NAN; }, "--ambient");
  bad([](ViewerOptions& o) { o.osc_port = 70000; }, "--osc");
  bad([](ViewerOptions& o) { o.screenshot = "x.png"; }, "--screenshot");
  bad([](ViewerOptions& o) { o.frames = 2, o.screenshot = "x.jpg"; }, "--screenshot");
  bad([](ViewerOptions& o) { o.methods = {"knn:99"}; }, "--methods");
  bad([](ViewerOptions& o) { o.direction = glm::dvec3(0, 0, 1); }, "--dir");
  EXPECT_TRUE(options_.check().ok());
  ViewerOptions missing = options_;
  missing.package = dir_ / "none.vlight";
  EXPECT_FALSE(ViewerSession::open(missing).ok());
}

// The session's frame is the relighter's frame for the same light: the same compositor.
TEST_F(SessionTest, FrameIsTheRelightersFrame) {
  options_.position = glm::dvec3(0.03, -0.02, 0.2);
  options_.cone_deg = 25.0;
  options_.background_loading = false;
  auto s = open(options_);
  ASSERT_TRUE(s);
  auto changed = s->step();
  ASSERT_TRUE(changed.ok()) << changed.message();
  EXPECT_TRUE(*changed);
  const FrameReport& r = s->report();
  EXPECT_EQ(r.method, "knn:4");
  EXPECT_EQ(r.pose_source, "start");
  EXPECT_EQ(r.info.weights.count, 4);
  EXPECT_TRUE(r.info.stand_ins.empty());

  auto pkg = Package::open(options_.package);
  ASSERT_TRUE(pkg.ok());
  RelightOptions ro;
  ro.method = *parse_method("knn:4");
  ro.ambient_t = 0.25;
  auto relighter = Relighter::create(*pkg, ro);
  ASSERT_TRUE(relighter.ok());
  Image expect;
  ASSERT_TRUE(relighter->render(r.light, &expect).ok());
  EXPECT_EQ(s->frame().pixels, expect.pixels);
  EXPECT_EQ(r.light.falloff, 0.2);

  // Nothing changed: no new render. A key that changes the frame: a new one.
  EXPECT_FALSE(*s->step());
  s->controller().key(Key::kAmbientUp);
  EXPECT_TRUE(*s->step());
  EXPECT_NEAR(s->report().ambient_t, 0.30, 1e-12);
  s->controller().key(Key::kNextMethod);
  EXPECT_TRUE(*s->step());
  EXPECT_EQ(s->report().method, "delaunay");
}

TEST_F(SessionTest, PlaysThePathInALoopAndRecordsWhatItShowed) {
  std::vector<VirtualLight> path = {pose({0.0, 0.0, 0.1}, 20), pose({0.05, 0.0, 0.1}, 25),
                                    pose({0.05, 0.05, 0.2}, 30)};
  ASSERT_TRUE(write_pose_path(dir_ / "p.csv", path).ok());
  options_.path = dir_ / "p.csv";
  options_.record = dir_ / "rec.csv";
  auto s = open(options_);
  ASSERT_TRUE(s);
  s->wait_ready();
  for (int i = 0; i < 5; ++i) {
    ASSERT_TRUE(s->step().ok());
    const VirtualLight& l = s->report().light;
    EXPECT_EQ(s->report().pose_source, "path");
    EXPECT_NEAR(glm::length(l.position - path[i % 3].position), 0.0, 1e-6) << i;
    EXPECT_EQ(*l.cone_half_angle_deg, *path[i % 3].cone_half_angle_deg);
  }
  s->stop_path();  // the mouse took over: the controller's pose again
  ASSERT_TRUE(s->step().ok());
  EXPECT_NE(s->report().pose_source, "path");
  ASSERT_TRUE(s->finish().ok());
  auto rec = read_pose_path(dir_ / "rec.csv");
  ASSERT_TRUE(rec.ok()) << rec.message();
  ASSERT_EQ(rec->size(), 6u);
  for (int i = 0; i < 5; ++i)
    EXPECT_NEAR(glm::length((*rec)[i].position - path[i % 3].position), 0.0, 1e-6);
}

TEST_F(SessionTest, BadPathIsAnErrorNamingTheLine) {
  std::ofstream(dir_ / "bad.csv") << "px,py,pz,dx,dy,dz\n0,0,0.1,0,0,1\n0,0,nan,0,0,1\n";
  options_.path = dir_ / "bad.csv";
  auto s = ViewerSession::open(options_);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("bad.csv:3"), std::string::npos) << s.message();
}

TEST_F(SessionTest, TrackerPoseTakesOverAndHolds) {
  options_.osc_port = 0;
  auto s = open(options_);
  ASSERT_TRUE(s);
  const int port = s->report().osc_port;
  ASSERT_GT(port, 0);
  lo_address to = lo_address_new("127.0.0.1", std::to_string(port).c_str());
  ASSERT_TRUE(
      lo_send(to, "/vlight/light", "fffffff", 0.04f, -0.03f, 0.15f, 0.0f, 0.0f, 1.0f, 33.0f) > 0);
  bool shown = false;
  for (int i = 0; i < 400 && !shown; ++i) {
    ASSERT_TRUE(s->step().ok());
    shown = std::abs(s->report().light.position.x - 0.04) < 1e-6;
    if (!shown) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_TRUE(shown);
  EXPECT_EQ(s->report().pose_source, "osc");
  EXPECT_EQ(*s->report().light.cone_half_angle_deg, 33.0);
  lo_send(to, "/vlight/light", "ffffff", 0.0f, 0.0f, NAN, 0.0f, 0.0f, 1.0f);  // refused
  for (int i = 0; i < 400 && s->report().osc_malformed == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_TRUE(s->step().ok());
  }
  ASSERT_TRUE(s->step().ok());
  EXPECT_NEAR(s->report().light.position.y, -0.03, 1e-6);  // the last good pose holds
  EXPECT_EQ(s->report().osc_good, 1u);
  EXPECT_GE(s->report().osc_malformed, 1u);
  lo_address_free(to);
}

// A fit is built on a thread while the previous method goes on; a method the package cannot
// have (hsh:4 needs 16 lights, there are 9) is reported and the previous method stays.
TEST_F(SessionTest, MethodsAreBuiltOnDemand) {
  options_.methods = {"knn:4", "ptm", "hsh:4"};
  auto s = open(options_);
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->step().ok());
  EXPECT_EQ(s->report().method, "knn:4");
  s->controller().key(Key::kNextMethod);
  ASSERT_TRUE(s->step().ok());
  s->wait_ready();
  ASSERT_TRUE(s->step().ok());
  EXPECT_EQ(s->report().method, "ptm");
  EXPECT_TRUE(s->report().preparing.empty());
  s->controller().key(Key::kNextMethod);
  ASSERT_TRUE(s->step().ok());
  s->wait_ready();
  ASSERT_TRUE(s->step().ok());
  EXPECT_EQ(s->report().method, "ptm");
  EXPECT_NE(s->report().method_error.find("hsh:4"), std::string::npos) << s->report().method_error;
}

// Issue 14: within a cache budget that holds 8 of 25 images, the loader keeps those nearest the
// light; once it has them the frame is the complete one (no stand-in), at one corner and, after
// the light crossed the grid, at the other, with at most the budget's images in memory.
TEST_F(SessionTest, WithinACacheBudgetTheImagesNearTheLightAreKept) {
  write_test_package(dir_ / "big.vlight", grid_positions(5, 0.05), 24, 16, true);
  options_.package = dir_ / "big.vlight";
  options_.methods = {"delaunay"};
  const uint64_t one = 24 * 16 * 6;
  options_.cache_budget = 8 * one;
  auto pkg = Package::open(options_.package);
  ASSERT_TRUE(pkg.ok());
  RelightOptions ro;
  ro.method = *parse_method("delaunay");
  ro.ambient_t = 0.25;
  auto reference = Relighter::create(*pkg, ro);
  ASSERT_TRUE(reference.ok());
  for (const glm::dvec3& at : {glm::dvec3(-0.09, -0.08, 0.0), glm::dvec3(0.09, 0.085, 0.0)}) {
    options_.position = at;
    auto s = open(options_);
    ASSERT_TRUE(s);
    for (int k = 0; k < 3; ++k) {  // frames with stand-ins until the loader has the images
      ASSERT_TRUE(s->step().ok());
      s->wait_ready();
    }
    ASSERT_TRUE(s->step().ok());
    // The loader and the frames' cache trims race (a CI run once saw a stand-in here): a few
    // more frames at the same light must settle it.
    for (int k = 0; k < 10 && !s->report().info.stand_ins.empty(); ++k) {
      s->wait_ready();
      ASSERT_TRUE(s->step().ok());
    }
    EXPECT_TRUE(s->report().info.stand_ins.empty()) << at.x;
    Image expect;
    ASSERT_TRUE(reference->render(s->report().light, &expect).ok());
    EXPECT_EQ(s->frame().pixels, expect.pixels) << at.x;
    EXPECT_LE(s->report().loaded, 8) << at.x;
    EXPECT_GE(s->report().loaded, 3) << at.x;
  }
  // One session whose light crosses the grid: what it holds follows the light.
  options_.position = glm::dvec3(-0.09, -0.08, 0.0);
  auto s = open(options_);
  ASSERT_TRUE(s);
  for (int step = 0; step <= 10; ++step) {
    const double t = step / 10.0;
    s->controller().set_pose(glm::dvec3(-0.09 + 0.18 * t, -0.08 + 0.165 * t, 0.0),
                             glm::dvec3(0, 0, 1), std::nullopt);
    for (int k = 0; k < 3; ++k) {
      ASSERT_TRUE(s->step().ok());
      s->wait_ready();
    }
    EXPECT_LE(s->report().loaded, 8) << step;
  }
  ASSERT_TRUE(s->step().ok());
  for (int k = 0; k < 10 && !s->report().info.stand_ins.empty(); ++k) {  // as above
    s->wait_ready();
    ASSERT_TRUE(s->step().ok());
  }
  EXPECT_TRUE(s->report().info.stand_ins.empty());
  Image expect;
  ASSERT_TRUE(reference->render(s->report().light, &expect).ok());
  EXPECT_EQ(s->frame().pixels, expect.pixels);
}

// A package's recommendation (eval --auto --save): the viewer starts on it when no --methods
// are given, built in the background (a display-space blend reads every image).
TEST_F(SessionTest, StartsOnThePackagesRecommendedMethod) {
  Recommendation rec;
  rec.method = "knn:2@display";
  ASSERT_TRUE(save_recommendation(options_.package, rec).ok());
  options_.methods.clear();
  auto s = open(options_);
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->step().ok());
  s->wait_ready();
  ASSERT_TRUE(s->step().ok());
  EXPECT_EQ(s->report().method, "knn:2@display");
  EXPECT_TRUE(s->report().method_error.empty()) << s->report().method_error;
}

// neural (issue 18): while the light moves, frames come from the model's student when the
// teacher is slower than student_above_ms (0 here: always), and from the teacher again once the
// light has been still for kStillMs; < 0 keeps the teacher.
TEST_F(SessionTest, NeuralShowsItsStudentWhileTheLightMoves) {
  std::mt19937 rng(3);
  std::normal_distribution<float> g(0.0f, 1.0f);
  auto layers = [&](std::vector<int> widths) {
    std::vector<NeuralLayer> out;
    for (size_t i = 0; i + 1 < widths.size(); ++i) {
      NeuralLayer l;
      l.in = widths[i], l.out = widths[i + 1];
      for (int e = 0; e < l.in * l.out; ++e) l.weights.push_back(g(rng) / std::sqrt(float(l.in)));
      l.bias.assign(size_t(l.out), 0.1f);
      out.push_back(l);
    }
    return out;
  };
  FittedModel m;
  m.spec = *parse_model_spec("neural");
  m.space = FitSpace::kDisplay;
  m.width = 24, m.height = 16;
  m.neural.code_size = 9;
  m.neural.light_input = NeuralLightInput::kCubic;
  m.neural.code_scale.assign(9, 0.01f);
  m.neural.code_bias.assign(9, -1.0f);
  for (int i = 0; i < 24 * 16 * 9; ++i) m.neural.codes.push_back(uint8_t(rng() & 0xff));
  m.neural.decoder = layers({25, 50, 50, 50, 3});
  m.neural.student = layers({25, 32, 32, 3});
  ASSERT_TRUE(write_model_exr(dir_ / "n.exr", m).ok());
  Recommendation rec;
  rec.method = "neural";
  rec.model = (dir_ / "n.exr").string();
  ASSERT_TRUE(save_recommendation(options_.package, rec).ok());
  options_.methods = {"neural"};
  for (double above : {0.0, -1.0}) {
    options_.student_above_ms = above;
    auto s = open(options_);
    ASSERT_TRUE(s);
    s->wait_ready();
    ASSERT_TRUE(s->step().ok());
    EXPECT_EQ(s->report().method, "neural") << s->report().method_error;
    ASSERT_TRUE(s->controller().set_pose({0.05, 0.02, 0}, {0, 0, 1}, std::nullopt));
    auto moved = s->step();
    ASSERT_TRUE(moved.ok() && *moved);
    const Image moving = s->frame();
    EXPECT_EQ(s->report().method, above < 0 ? "neural" : "neural-student");
    EXPECT_EQ(s->report().stand_in_student, above >= 0);
    auto again = s->step();  // still, but not for kStillMs yet
    ASSERT_TRUE(again.ok());
    EXPECT_FALSE(*again);
    if (above < 0) continue;
    std::this_thread::sleep_for(std::chrono::milliseconds(int(ViewerOptions::kStillMs) + 20));
    auto still = s->step();
    ASSERT_TRUE(still.ok() && *still);
    EXPECT_EQ(s->report().method, "neural");
    EXPECT_FALSE(s->report().stand_in_student);
    double diff = 0;  // the teacher's frame of the same pose is another network's
    for (size_t i = 0; i < moving.pixels.size(); ++i) {
      ASSERT_TRUE(std::isfinite(s->frame().pixels[i]));
      diff = std::max(diff, double(std::abs(moving.pixels[i] - s->frame().pixels[i])));
    }
    EXPECT_GT(diff, 1e-3);
  }
}

TEST_F(SessionTest, LayersViewIsFivePanelsWide) {
  options_.layers = true;
  auto s = open(options_);
  ASSERT_TRUE(s);
  s->wait_ready();
  ASSERT_TRUE(s->step().ok());
  EXPECT_EQ(s->frame().width, 5 * 24);
  EXPECT_EQ(s->frame().height, 16);
  EXPECT_TRUE(s->report().layers);
  for (float v : s->frame().pixels) ASSERT_TRUE(std::isfinite(v));
}

// Background loading: the first frames may use stand-ins; once everything is loaded the frame is
// re-rendered without them.
TEST_F(SessionTest, BackgroundLoadingFillsIn) {
  auto s = open(options_);
  ASSERT_TRUE(s);
  ASSERT_TRUE(s->step().ok());
  EXPECT_EQ(s->report().total, 9);
  s->wait_ready();
  ASSERT_TRUE(s->step().ok());
  EXPECT_EQ(s->report().loaded, 9);
  EXPECT_TRUE(s->report().info.stand_ins.empty());
  EXPECT_FALSE(s->report().info.ambient_pending);
  EXPECT_TRUE(s->report().load_error.empty());
}

// The geometry-based modes in the viewer: the frame is the modes' compositor output for the same
// light and object pose; a tracked object (/vlight/object) moves the shadow.
TEST(SessionModes, RvRigidFrameIsTheModesFrameAndTheObjectCanBeTracked) {
  TempDir dir;
  write_sphere_obj(dir / "ball.obj", 0.06, 16, 32);
  ViewerOptions o;
  o.mode = "rv";
  o.model = dir / "ball.obj";
  o.model_position = glm::dvec3(-0.05, -0.05, 1.3);
  o.position = glm::dvec3(0.05, -0.15, 0.5);
  o.cone_deg = 25.0;
  o.shadow_size = 256;
  o.osc_port = 0;
  auto s = ViewerSession::open(o);
  ASSERT_TRUE(s.ok()) << s.message();
  EXPECT_EQ((*s)->grid(), nullptr);
  ASSERT_TRUE((*s)->step().ok());
  const FrameReport& r = (*s)->report();
  EXPECT_EQ(r.method, "rv rigid");
  EXPECT_GT(r.shadow_fraction, 0.01);
  EXPECT_FALSE(*(*s)->step());  // nothing changed

  auto world = modes::World::create(capture::sample_scene(), 0.05);
  auto ball = modes::RealObject::load(dir / "ball.obj");
  ASSERT_TRUE(world.ok() && ball.ok());
  modes::ObjectPose pose;
  pose.position = *o.model_position;
  modes::ShadowOptions so;
  so.shadow_size = 256;
  const FrameLayers L =
      modes::compose(*world, r.light, modes::rigid_shadow(*world, *ball, pose, r.light, so), 0.25);
  EXPECT_EQ((*s)->frame().pixels, L.I.pixels);

  // A tracked object: the shadow moves (here off the world: only the virtual objects' remain).
  const double with_ball = r.shadow_fraction;
  lo_address to = lo_address_new("127.0.0.1", std::to_string(r.osc_port).c_str());
  ASSERT_GT(lo_send(to, "/vlight/object", "ffffff", 3.0f, 0.0f, 1.3f, 0.0f, 0.0f, 0.0f), 0);
  lo_address_free(to);
  for (int i = 0; i < 400 && std::abs((*s)->report().object_position.x - 3.0) > 1e-6; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
    ASSERT_TRUE((*s)->step().ok());
  }
  EXPECT_NEAR((*s)->report().object_position.x, 3.0, 1e-6);
  EXPECT_LT((*s)->report().shadow_fraction, with_ball - 0.01);
}

TEST(SessionModes, OptionsForTheModes) {
  ViewerOptions o;
  o.mode = "rv";
  EXPECT_FALSE(o.check().ok());  // neither --model nor --camera
  o.model = "x.obj";
  EXPECT_TRUE(o.check().ok());
  o.camera = "frames/";
  EXPECT_FALSE(o.check().ok());  // both
  o.model.clear();
  EXPECT_FALSE(o.check().ok());  // --camera without --intrinsics
  o.mode = "vr";
  EXPECT_FALSE(o.check().ok());
  o.mode = "xx";
  EXPECT_EQ(o.check().message().rfind("--mode", 0), 0u);
  ViewerOptions bad;
  bad.mode = "rv";
  bad.model = "missing.obj";
  auto s = ViewerSession::open(bad);
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("missing.obj"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace vlight::test
