// `vlight view` end to end, in a real window (under Xvfb in CI: test.sh starts one): the
// screenshot against `vlight render` of the same pose, the layers view, a tracker sending real
// UDP packets to the running viewer (and a storm of 10,000 malformed ones first), recording,
// usage errors, and the one-line message without a display.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <lo/lo.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "test_support.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/methods.h"
#include "vlight/lightfield/pose_path.h"

namespace vlight::test {
namespace {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

// A running `vlight` with its stdout and stderr on pipes, read as it runs (so a chatty child
// never blocks on a full pipe). Killed and reaped if a test gives up on it.
struct RunResult {
  int status = -1;
  std::string out, err;
};

class Child {
 public:
  Child(const std::vector<std::string>& args, bool with_display) {
    int o[2], e[2];
    if (pipe(o) != 0 || pipe(e) != 0) return;
    pid_ = fork();
    if (pid_ == 0) {
      dup2(o[1], 1);
      dup2(e[1], 2);
      close(o[0]), close(o[1]), close(e[0]), close(e[1]);
      if (!with_display) unsetenv("DISPLAY"), unsetenv("WAYLAND_DISPLAY");
      std::vector<char*> argv;
      argv.push_back(const_cast<char*>(VLIGHT_BINARY));
      for (const auto& a : args) argv.push_back(const_cast<char*>(a.c_str()));
      argv.push_back(nullptr);
      execv(VLIGHT_BINARY, argv.data());
      _exit(127);
    }
    close(o[1]), close(e[1]);
    fd_[0] = o[0];
    fd_[1] = e[0];
  }
  ~Child() {
    if (pid_ > 0 && !done_) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    for (int fd : fd_)
      if (fd >= 0) close(fd);
  }
  bool started() const { return pid_ > 0; }

  // Reads what is there, waiting up to `ms`; false once both pipes are closed.
  bool pump(int ms) {
    pollfd p[2] = {{fd_[0], POLLIN, 0}, {fd_[1], POLLIN, 0}};
    if (fd_[0] < 0 && fd_[1] < 0) return false;
    if (poll(p, 2, ms) <= 0) return true;
    for (int i = 0; i < 2; ++i) {
      if (fd_[i] < 0 || !(p[i].revents & (POLLIN | POLLHUP))) continue;
      char buf[4096];
      const ssize_t n = read(fd_[i], buf, sizeof(buf));
      if (n > 0)
        (i ? result_.err : result_.out).append(buf, size_t(n));
      else
        close(fd_[i]), fd_[i] = -1;
    }
    return true;
  }
  // Waits (up to `timeout`) for a stderr line containing `text`; returns that line.
  std::string wait_for_line(const std::string& text,
                            std::chrono::seconds timeout = std::chrono::seconds(60)) {
    const auto t0 = std::chrono::steady_clock::now();
    while (std::chrono::steady_clock::now() - t0 < timeout) {
      const size_t at = result_.err.find(text);
      if (at != std::string::npos) {
        const size_t b = result_.err.rfind('\n', at), e = result_.err.find('\n', at);
        if (e != std::string::npos)
          return result_.err.substr(b == std::string::npos ? 0 : b + 1,
                                    e - (b == std::string::npos ? 0 : b + 1));
      }
      if (!pump(10)) break;
    }
    return {};
  }
  // Waits for the child to exit (killing it after `timeout`), calling `tick` every ~2 ms.
  RunResult finish(std::function<void()> tick = {},
                   std::chrono::seconds timeout = std::chrono::seconds(120)) {
    const auto t0 = std::chrono::steady_clock::now();
    int raw = 0;
    for (;;) {
      if (waitpid(pid_, &raw, WNOHANG) == pid_) break;
      if (std::chrono::steady_clock::now() - t0 > timeout) {
        kill(pid_, SIGKILL);
        waitpid(pid_, &raw, 0);
        ADD_FAILURE() << "vlight did not finish in time";
        break;
      }
      if (tick) tick();
      pump(2);
    }
    done_ = true;
    while (pump(100)) {
    }
    result_.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
    return result_;
  }

 private:
  pid_t pid_ = -1;
  int fd_[2] = {-1, -1};
  bool done_ = false;
  RunResult result_;
};

RunResult vlight(const std::vector<std::string>& args, bool with_display = true) {
  Child c(args, with_display);
  return c.finish();
}

// The window tests need a display: skipped without one, unless the run requires it (test.sh).
bool have_display() {
  const char* d = std::getenv("DISPLAY");
  if (d && *d) return true;
  const char* req = std::getenv("VLIGHT_REQUIRE_DISPLAY");
  if (req && std::string(req) == "1")
    ADD_FAILURE() << "VLIGHT_REQUIRE_DISPLAY=1 but DISPLAY is not set";
  return false;
}
#define NEED_DISPLAY() \
  if (!have_display()) GTEST_SKIP() << "no X display (run under Xvfb: scripts/test.sh starts one)"

// 8-bit comparison of two PNGs: the largest difference in code values and the PSNR.
struct Diff {
  int max_codes = 999;
  double psnr_db = 0;
  int width = 0, height = 0;
};
Diff compare_png(const fs::path& a, const fs::path& b, int x0 = 0, int panel_width = 0) {
  auto A = read_image(a), B = read_image(b);
  Diff d;
  if (!A.ok() || !B.ok()) {
    ADD_FAILURE() << (A.ok() ? B.message() : A.message());
    return d;
  }
  d.width = A->width;
  d.height = A->height;
  const int w = panel_width ? panel_width : A->width;
  if (w != B->width || A->height != B->height || A->channels < 3 || B->channels < 3) {
    ADD_FAILURE() << "sizes differ: " << A->width << "x" << A->height << " vs " << B->width << "x"
                  << B->height;
    return d;
  }
  double se = 0;
  d.max_codes = 0;
  for (int y = 0; y < B->height; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const int va = int(std::lround(A->at(x0 + x, y, c) * 255)),
                  vb = int(std::lround(B->at(x, y, c) * 255));
        d.max_codes = std::max(d.max_codes, std::abs(va - vb));
        se += double(va - vb) * (va - vb);
      }
  const double mse = se / (double(w) * B->height * 3);
  d.psnr_db = mse > 0 ? 10 * std::log10(255.0 * 255.0 / mse) : 100.0;
  return d;
}

std::vector<char> osc_message(const char* path, const std::vector<float>& values) {
  lo_message m = lo_message_new();
  for (float v : values) lo_message_add_float(m, v);
  size_t size = 0;
  void* data = lo_message_serialise(m, path, nullptr, &size);
  std::vector<char> out(static_cast<char*>(data), static_cast<char*>(data) + size);
  free(data);
  lo_message_free(m);
  return out;
}

class UdpSender {
 public:
  explicit UdpSender(int port) : fd_(socket(AF_INET, SOCK_DGRAM, 0)) {
    to_.sin_family = AF_INET;
    to_.sin_port = htons(uint16_t(port));
    to_.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  }
  ~UdpSender() { close(fd_); }
  void send(const std::vector<char>& b) {
    sendto(fd_, b.data(), b.size(), 0, reinterpret_cast<const sockaddr*>(&to_), sizeof(to_));
  }

 private:
  int fd_;
  sockaddr_in to_{};
};

// One small synthesised package (3x3 lights, 64x48) for every test.
class View : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    RunResult plan = vlight({"capture", "plan", "--levels", "3x3@0.2", "-o", path("plan.json")});
    ASSERT_EQ(plan.status, 0) << plan.err;
    RunResult synth = vlight(
        {"capture", "synth", "--plan", path("plan.json"), "--size", "64x48", "-q", "-o", pkg()});
    ASSERT_EQ(synth.status, 0) << synth.err;
  }
  static void TearDownTestSuite() { delete dir_; }
  static std::string pkg() { return path("s.vlight"); }

 public:
  static std::string path(const std::string& s) { return (*dir_ / s).string(); }
  static TempDir* dir_;
};
TempDir* View::dir_ = nullptr;

TEST_F(View, WithoutADisplaySaysSoInOneLine) {
  RunResult r = vlight({"view", pkg(), "--frames", "2"}, /*with_display=*/false);
  EXPECT_EQ(r.status, 1) << r.err;
  EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  EXPECT_NE(r.err.find("no display"), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("vlight render"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

TEST_F(View, UsageAndDataErrors) {
  for (const auto& args : std::vector<std::vector<std::string>>{
           {"view", pkg(), "--frames", "0"},
           {"view", pkg(), "--screenshot", path("x.png")},
           {"view", pkg(), "--frames", "2", "--screenshot", path("x.jpg")},
           {"view", pkg(), "--methods", "knn:0"},
           {"view", pkg(), "--cone", "95"},
           {"view", pkg(), "--dir", "0,0,1"},
           {"view", pkg(), "--cone", "20", "--no-cone"},
           {"view", pkg(), "--osc", "70000"}}) {
    RunResult r = vlight(args, false);
    EXPECT_EQ(r.status, 2) << args[2] << ": " << r.err;
    EXPECT_EQ(std::count(r.err.begin(), r.err.end(), '\n'), 1) << r.err;
  }
  NEED_DISPLAY();
  RunResult missing = vlight({"view", path("none.vlight"), "--frames", "1"});
  EXPECT_EQ(missing.status, 1);
  EXPECT_EQ(std::count(missing.err.begin(), missing.err.end(), '\n'), 1) << missing.err;
  EXPECT_NE(missing.err.find("none.vlight"), std::string::npos) << missing.err;
  std::ofstream(path("bad.csv")) << "0,0,0.1,0,0,1\n0,0,0.1,0,zero,1\n";
  RunResult bad = vlight({"view", pkg(), "--path", path("bad.csv"), "--frames", "1"});
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.err.find("bad.csv:2"), std::string::npos) << bad.err;
  EXPECT_FALSE(fs::exists(path("x.png")));
}

// The window shows the frame `vlight render` writes: the same compositor and display transform
// (the viewer's table path is within one code value of the exact one).
TEST_F(View, ScreenshotMatchesRender) {
  NEED_DISPLAY();
  for (const std::string method : {"nearest", "knn:4", "delaunay", "nearfield", "ptm"}) {
    const std::string shot = path("view-" + method + ".png"),
                      ref = path("render-" + method + ".png");
    RunResult v =
        vlight({"view", pkg(), "--methods", method, "--pos", "0.04,-0.03,0.15", "--cone", "22",
                "--ambient", "0.25", "--frames", "3", "--screenshot", shot, "--json"});
    ASSERT_EQ(v.status, 0) << v.err;
    auto j = nlohmann::json::parse(v.out);
    EXPECT_EQ(j["last"]["method"], method);
    EXPECT_EQ(j["last"]["loaded"], 9);
    EXPECT_EQ(j["last"]["stand_ins"], 0);
    RunResult r = vlight({"render", pkg(), "--method", method, "--pos", "0.04,-0.03,0.15", "--cone",
                          "22", "--ambient", "0.25", "-q", "-o", ref});
    ASSERT_EQ(r.status, 0) << r.err;
    Diff d = compare_png(shot, ref);
    EXPECT_EQ(d.width, 64);
    EXPECT_LE(d.max_codes, 1) << method;
    EXPECT_GE(d.psnr_db, 50.0) << method;
    std::printf("[ view vs render ] %-9s max %d code, %.1f dB\n", method.c_str(), d.max_codes,
                d.psnr_db);
  }
}

// One set of defaults (methods.h): with nothing but the pose, the viewer shows the picture
// `vlight render` writes for it — the same method, t and (no) cone.
TEST_F(View, DefaultOptionsGiveRendersPicture) {
  NEED_DISPLAY();
  const std::string shot = path("view-default.png"), ref = path("render-default.png");
  RunResult v = vlight(
      {"view", pkg(), "--pos", "0.04,-0.03,0.15", "--frames", "3", "--screenshot", shot, "--json"});
  ASSERT_EQ(v.status, 0) << v.err;
  auto j = nlohmann::json::parse(v.out);
  EXPECT_EQ(j["last"]["method"], std::string(kDefaultMethod));
  EXPECT_EQ(j["last"]["ambient_t"], kDefaultAmbientT);
  EXPECT_TRUE(j["last"]["cone_deg"].is_null());
  RunResult r = vlight({"render", pkg(), "--pos", "0.04,-0.03,0.15", "-q", "-o", ref});
  ASSERT_EQ(r.status, 0) << r.err;
  Diff d = compare_png(shot, ref);
  EXPECT_LE(d.max_codes, 1);
  EXPECT_GE(d.psnr_db, 50.0);
  // The test can fail: the defaults are a real choice, not an empty frame of both.
  RunResult other = vlight({"render", pkg(), "--pos", "0.04,-0.03,0.15", "--method", "nearest",
                            "--ambient", "0", "-q", "-o", path("render-other.png")});
  ASSERT_EQ(other.status, 0) << other.err;
  EXPECT_GT(compare_png(shot, path("render-other.png")).max_codes, 1);
  std::printf("[ view vs render, defaults ] max %d code, %.1f dB\n", d.max_codes, d.psnr_db);
}

TEST_F(View, PathPlaybackAndRecording) {
  NEED_DISPLAY();
  std::vector<VirtualLight> poses;
  for (int i = 0; i < 5; ++i) {
    VirtualLight l;
    l.position = {0.02 * i - 0.04, 0.01 * i, 0.1};
    l.direction = glm::normalize(glm::dvec3(0, 0, 1) - l.position);
    l.cone_half_angle_deg = 18.0 + i;
    poses.push_back(l);
  }
  ASSERT_TRUE(write_pose_path(path("path.csv"), poses).ok());
  RunResult v =
      vlight({"view", pkg(), "--methods", "delaunay", "--path", path("path.csv"), "--frames", "5",
              "--record", path("rec.csv"), "--screenshot", path("path-last.png")});
  ASSERT_EQ(v.status, 0) << v.err;
  auto rec = read_pose_path(path("rec.csv"));
  ASSERT_TRUE(rec.ok()) << rec.message();
  ASSERT_EQ(rec->size(), 5u);  // one pose per frame
  for (int i = 0; i < 5; ++i) {
    EXPECT_NEAR(glm::length((*rec)[i].position - poses[i].position), 0.0, 1e-6);
    EXPECT_EQ(*(*rec)[i].cone_half_angle_deg, *poses[i].cone_half_angle_deg);
  }
  const auto& last = poses.back();
  char pos[128], dir[128];
  std::snprintf(pos, sizeof(pos), "%.6f,%.6f,%.6f", last.position.x, last.position.y,
                last.position.z);
  std::snprintf(dir, sizeof(dir), "%.6f,%.6f,%.6f", last.direction.x, last.direction.y,
                last.direction.z);
  RunResult r = vlight({"render", pkg(), "--method", "delaunay", "--pos", pos, "--dir", dir,
                        "--cone", "22", "--ambient", "0.25", "-q", "-o", path("path-ref.png")});
  ASSERT_EQ(r.status, 0) << r.err;
  Diff d = compare_png(path("path-last.png"), path("path-ref.png"));
  EXPECT_LE(d.max_codes, 1);
}

// The layers view: S, M, K, A, I side by side; its I panel is the frame itself.
TEST_F(View, LayersView) {
  NEED_DISPLAY();
  RunResult v = vlight({"view", pkg(), "--methods", "knn:4", "--pos", "0.04,-0.03,0.15", "--cone",
                        "22", "--layers", "--frames", "2", "--screenshot", path("layers.png")});
  ASSERT_EQ(v.status, 0) << v.err;
  RunResult r = vlight({"render", pkg(), "--method", "knn:4", "--pos", "0.04,-0.03,0.15", "--cone",
                        "22", "--ambient", "0.25", "-q", "-o", path("layers-ref.png")});
  ASSERT_EQ(r.status, 0) << r.err;
  Diff d = compare_png(path("layers.png"), path("layers-ref.png"), 4 * 64, 64);
  EXPECT_EQ(d.width, 5 * 64);
  EXPECT_LE(d.max_codes, 1);
}

// A tracker on loopback: the viewer shows the pose it sent (checked against `vlight render`),
// also after a storm of 10,000 random and malformed packets, which are counted and ignored.
void tracker_run(const std::string& tag, bool storm) {
  const std::string shot = View::path("osc-" + tag + ".png");
  Child c({"view", View::path("s.vlight"), "--methods", "knn:4", "--osc", "0", "--frames", "600",
           "--ambient", "0.25", "--screenshot", shot, "--json"},
          true);
  ASSERT_TRUE(c.started());
  const std::string line = c.wait_for_line("listening for /vlight/light on 127.0.0.1:");
  ASSERT_FALSE(line.empty()) << "the viewer never said where it listens";
  const int port = std::atoi(line.c_str() + line.rfind(':') + 1);
  ASSERT_GT(port, 0) << line;
  UdpSender udp(port);
  const auto good = osc_message("/vlight/light", {0.05f, 0.02f, 0.12f, -0.1f, 0.0f, 1.0f, 26.0f});
  udp.send(good);  // a good pose first: it must survive the storm
  if (storm) {
    std::mt19937 r(seed());
    std::uniform_int_distribution<int> byte(0, 255), len(0, 120), kind(0, 5);
    for (int i = 0; i < 10000; ++i) {
      std::vector<char> b;
      switch (kind(r)) {
        case 0:
          b.resize(len(r));
          for (char& ch : b) ch = char(byte(r));
          break;
        case 1:
          b = osc_message("/vlight/light", {0, 0, 0.1f, 0, 0, 1});
          b.resize(b.size() / 2);
          break;
        case 2:
          b = osc_message("/vlight/lamp", {0, 0, 0.1f, 0, 0, 1});
          break;
        case 3:
          b = osc_message("/vlight/light", {0, 0, NAN, 0, 0, 1});
          break;
        case 4:
          b = osc_message("/vlight/light", {0, 0, 0.1f, 0, 0});
          break;
        default:
          b = osc_message("/vlight/light", {0, 0, 0.1f, 0, 0, 0});
          break;  // zero direction
      }
      udp.send(b);
      if (i % 64 == 63)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));  // a fast tracker, not a flood
    }
  }
  RunResult run = c.finish([&] { udp.send(good); });
  ASSERT_EQ(run.status, 0) << run.err;
  auto j = nlohmann::json::parse(run.out);
  const auto& last = j["last"];
  EXPECT_EQ(last["pose_source"], "osc");
  EXPECT_NEAR(double(last["position"][0]), 0.05, 1e-4);
  EXPECT_NEAR(double(last["position"][2]), 0.12, 1e-4);
  EXPECT_NEAR(double(last["cone_deg"]), 26.0, 1e-9);
  EXPECT_GE(int(last["osc"]["good"]), 1);
  if (storm) {
    // Loopback may still drop some; most arrive, and every one that does is refused.
    EXPECT_GE(int(last["osc"]["malformed"]), 5000) << last.dump();
    std::printf("[ osc storm ] %d of 10000 malformed packets received and ignored\n",
                int(last["osc"]["malformed"]));
  }
  const glm::dvec3 d = glm::normalize(glm::dvec3(-0.1, 0.0, 1.0));
  char dir[128];
  std::snprintf(dir, sizeof(dir), "%.9f,%.9f,%.9f", d.x, d.y, d.z);
  const std::string ref = View::path("osc-ref-" + tag + ".png");
  RunResult r =
      vlight({"render", View::path("s.vlight"), "--method", "knn:4", "--pos", "0.05,0.02,0.12",
              "--dir", dir, "--cone", "26", "--ambient", "0.25", "-q", "-o", ref});
  ASSERT_EQ(r.status, 0) << r.err;
  Diff diff = compare_png(shot, ref);
  EXPECT_LE(diff.max_codes, 1);
}

TEST_F(View, TrackerPoseIsShown) {
  NEED_DISPLAY();
  tracker_run("plain", false);
}

TEST_F(View, TrackerStormIsCountedAndTheViewerStillAnswers) {
  NEED_DISPLAY();
  tracker_run("storm", true);
}

// A scripted run's last frame waits for the first fit: one frame is enough for a screenshot.
TEST_F(View, OneFrameWaitsForTheFit) {
  NEED_DISPLAY();
  RunResult v = vlight({"view", pkg(), "--methods", "ptm", "--pos", "0.04,-0.03,0.15", "--cone",
                        "22", "--frames", "1", "--screenshot", path("fit1.png"), "--json"});
  ASSERT_EQ(v.status, 0) << v.err;
  EXPECT_EQ(nlohmann::json::parse(v.out)["last"]["method"], "ptm");
  auto header = read_image_header(path("fit1.png"));
  ASSERT_TRUE(header.ok()) << header.message();
  EXPECT_EQ(header->width, 64);
  EXPECT_EQ(header->height, 48);
}

// A package that cannot have the only method: an error, and no screenshot.
TEST_F(View, AMethodThePackageCannotHaveIsAnError) {
  NEED_DISPLAY();
  RunResult v = vlight(
      {"view", pkg(), "--methods", "hsh:4", "--frames", "3", "--screenshot", path("none.png")});
  EXPECT_EQ(v.status, 1) << v.err;
  EXPECT_EQ(std::count(v.err.begin(), v.err.end(), '\n'), 1) << v.err;
  EXPECT_NE(v.err.find("hsh:4"), std::string::npos) << v.err;
  EXPECT_FALSE(fs::exists(path("none.png")));
}

// A recorded omnidirectional session plays back omnidirectional (rows without a cone), as
// `vlight render --path` reads them.
TEST_F(View, RecordedOmniPosesPlayBackOmni) {
  NEED_DISPLAY();
  RunResult a = vlight({"view", pkg(), "--no-cone", "--pos", "0.02,0.01,0.1", "--frames", "2",
                        "--record", path("omni.csv")});
  ASSERT_EQ(a.status, 0) << a.err;
  RunResult b = vlight({"view", pkg(), "--path", path("omni.csv"), "--frames", "2", "--json"});
  ASSERT_EQ(b.status, 0) << b.err;
  EXPECT_TRUE(nlohmann::json::parse(b.out)["last"]["cone_deg"].is_null()) << b.out;
}

// The geometry-based modes in the window: its screenshot is `vlight rv`'s / `vlight vr`'s frame.
TEST_F(View, ModesMatchTheirCommands) {
  NEED_DISPLAY();
  write_sphere_obj(path("ball.obj"), 0.06, 16, 32);
  const std::vector<std::string> common = {
      "--model", path("ball.obj"), "--model-at", "-0.05,-0.05,1.3",
      "--pos",   "0.05,-0.15,0.5", "--cone",     "25"};
  auto with = [&](std::vector<std::string> a, const std::vector<std::string>& b) {
    a.insert(a.end(), b.begin(), b.end());
    return a;
  };
  RunResult v = vlight(
      with({"view", "--mode", "rv", "--frames", "2", "--screenshot", path("view-rv.png"), "--json"},
           common));
  ASSERT_EQ(v.status, 0) << v.err;
  EXPECT_EQ(nlohmann::json::parse(v.out)["last"]["method"], "rv rigid");
  RunResult r = vlight(with({"rv", "-o", path("rv.png"), "--json"}, common));
  ASSERT_EQ(r.status, 0) << r.err;
  EXPECT_LE(compare_png(path("view-rv.png"), path("rv.png")).max_codes, 1);
  // One modes runner: the same numbers from both front ends (and a shadow to count).
  const double rv_share =
      nlohmann::json::parse(r.out)["frames"][0]["shadow_fraction"].get<double>();
  EXPECT_GT(rv_share, 0.001);
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(v.out)["last"]["shadow_fraction"].get<double>(), rv_share);

  std::ofstream(path("proj.json"))
      << R"({"width": 160, "height": 120, "fov_y_deg": 40, "position": [0, 0, 0],
      "direction": [0, 0, 1], "cone_deg": 25})";
  const std::vector<std::string> vr = {"--model", path("ball.obj"), "--model-at",
                                       "0,0,1.0", "--projector",    path("proj.json")};
  RunResult vv = vlight(with({"view", "--mode", "vr", "--pos", "0,0,0", "--dir", "0,0,1",
                              "--frames", "2", "--screenshot", path("view-vr.png"), "--json"},
                             vr));
  ASSERT_EQ(vv.status, 0) << vv.err;
  RunResult rr = vlight(with({"vr", "-o", path("vr.png"), "--json"}, vr));
  ASSERT_EQ(rr.status, 0) << rr.err;
  EXPECT_LE(compare_png(path("view-vr.png"), path("vr.png")).max_codes, 1);
  const double vr_share =
      nlohmann::json::parse(rr.out)["frames"][0]["shadow_fraction"].get<double>();
  EXPECT_GT(vr_share, 0.01);
  EXPECT_DOUBLE_EQ(nlohmann::json::parse(vv.out)["last"]["shadow_fraction"].get<double>(),
                   vr_share);
}

}  // namespace
}  // namespace vlight::test
