// `vlight view` end to end, in a real window (under Xvfb in CI: test.sh starts one): the
// screenshot against `vlight render` of the same pose, the layers view, a tracker sending real
// UDP packets to the running viewer (and a storm of 10,000 malformed ones first), recording,
// usage errors, and the one-line message without a display.
#include <gtest/gtest.h>

#include <arpa/inet.h>
#include <fcntl.h>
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
#include <nlohmann/json.hpp>
#include <random>
#include <thread>

#include "test_support.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/pose_path.h"

namespace vlight::test {
namespace {
namespace fs = std::filesystem;
using namespace vlight::lightfield;

// A running `vlight` with its stdout and stderr on pipes.
struct Child {
  pid_t pid = -1;
  int out = -1, err = -1;
};

Child spawn(const std::vector<std::string>& args, bool with_display = true) {
  int o[2], e[2];
  if (pipe(o) != 0 || pipe(e) != 0) return {};
  Child c;
  c.pid = fork();
  if (c.pid == 0) {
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
  c.out = o[0];
  c.err = e[0];
  return c;
}

// Reads one line of the child's stderr (blocking; empty at end of file).
std::string read_line(int fd) {
  std::string line;
  char ch;
  while (read(fd, &ch, 1) == 1 && ch != '\n') line += ch;
  return line;
}

std::string drain(int fd) {
  std::string s;
  char buf[4096];
  ssize_t n;
  while ((n = read(fd, buf, sizeof(buf))) > 0) s.append(buf, size_t(n));
  close(fd);
  return s;
}

struct RunResult {
  int status = -1;
  std::string out, err;
};

// Waits for the child (killing it after `timeout`), then collects what it printed. While it
// runs, `tick` is called every 2 ms (a tracker sending poses).
RunResult finish(Child& c, std::function<void()> tick = {}, std::chrono::seconds timeout = std::chrono::seconds(120)) {
  const auto t0 = std::chrono::steady_clock::now();
  int raw = 0;
  for (;;) {
    pid_t r = waitpid(c.pid, &raw, WNOHANG);
    if (r == c.pid) break;
    if (std::chrono::steady_clock::now() - t0 > timeout) {
      kill(c.pid, SIGKILL);
      waitpid(c.pid, &raw, 0);
      ADD_FAILURE() << "vlight view did not finish in time";
      break;
    }
    if (tick) tick();
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  RunResult run;
  run.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  run.out = drain(c.out);
  run.err = drain(c.err);
  return run;
}

RunResult vlight(const std::vector<std::string>& args, bool with_display = true) {
  Child c = spawn(args, with_display);
  return finish(c);
}

// The window tests need a display: skipped without one, unless the run requires it (test.sh).
bool have_display() {
  const char* d = std::getenv("DISPLAY");
  if (d && *d) return true;
  const char* req = std::getenv("VLIGHT_REQUIRE_DISPLAY");
  if (req && std::string(req) == "1") ADD_FAILURE() << "VLIGHT_REQUIRE_DISPLAY=1 but DISPLAY is not set";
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
    ADD_FAILURE() << "sizes differ: " << A->width << "x" << A->height << " vs " << B->width << "x" << B->height;
    return d;
  }
  double se = 0;
  d.max_codes = 0;
  for (int y = 0; y < B->height; ++y)
    for (int x = 0; x < w; ++x)
      for (int c = 0; c < 3; ++c) {
        const int va = int(std::lround(A->at(x0 + x, y, c) * 255)), vb = int(std::lround(B->at(x, y, c) * 255));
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
    RunResult synth = vlight({"capture", "synth", "--plan", path("plan.json"), "--size", "64x48", "-q", "-o", pkg()});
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
    const std::string shot = path("view-" + method + ".png"), ref = path("render-" + method + ".png");
    RunResult v = vlight({"view", pkg(), "--methods", method, "--pos", "0.04,-0.03,0.15", "--cone", "22",
                    "--ambient", "0.25", "--frames", "3", "--screenshot", shot, "--json"});
    ASSERT_EQ(v.status, 0) << v.err;
    auto j = nlohmann::json::parse(v.out);
    EXPECT_EQ(j["last"]["method"], method);
    EXPECT_EQ(j["last"]["loaded"], 9);
    EXPECT_EQ(j["last"]["stand_ins"], 0);
    RunResult r = vlight({"render", pkg(), "--method", method, "--pos", "0.04,-0.03,0.15", "--cone", "22",
                    "--ambient", "0.25", "-q", "-o", ref});
    ASSERT_EQ(r.status, 0) << r.err;
    Diff d = compare_png(shot, ref);
    EXPECT_EQ(d.width, 64);
    EXPECT_LE(d.max_codes, 1) << method;
    EXPECT_GE(d.psnr_db, 50.0) << method;
    std::printf("[ view vs render ] %-9s max %d code, %.1f dB\n", method.c_str(), d.max_codes, d.psnr_db);
  }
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
  RunResult v = vlight({"view", pkg(), "--methods", "delaunay", "--path", path("path.csv"), "--frames", "5",
                  "--record", path("rec.csv"), "--screenshot", path("path-last.png")});
  ASSERT_EQ(v.status, 0) << v.err;
  auto rec = read_pose_path(path("rec.csv"));
  ASSERT_TRUE(rec.ok()) << rec.message();
  // The last frame repeats the last pose once everything is loaded: recorded once.
  ASSERT_EQ(rec->size(), 5u);
  for (int i = 0; i < 5; ++i) {
    EXPECT_NEAR(glm::length((*rec)[i].position - poses[i].position), 0.0, 1e-6);
    EXPECT_EQ(*(*rec)[i].cone_half_angle_deg, *poses[i].cone_half_angle_deg);
  }
  const auto& last = poses.back();
  char pos[128], dir[128];
  std::snprintf(pos, sizeof(pos), "%.6f,%.6f,%.6f", last.position.x, last.position.y, last.position.z);
  std::snprintf(dir, sizeof(dir), "%.6f,%.6f,%.6f", last.direction.x, last.direction.y, last.direction.z);
  RunResult r = vlight({"render", pkg(), "--method", "delaunay", "--pos", pos, "--dir", dir, "--cone", "22",
                  "--ambient", "0.25", "-q", "-o", path("path-ref.png")});
  ASSERT_EQ(r.status, 0) << r.err;
  Diff d = compare_png(path("path-last.png"), path("path-ref.png"));
  EXPECT_LE(d.max_codes, 1);
}

// The layers view: S, M, K, A, I side by side; its I panel is the frame itself.
TEST_F(View, LayersView) {
  NEED_DISPLAY();
  RunResult v = vlight({"view", pkg(), "--methods", "knn:4", "--pos", "0.04,-0.03,0.15", "--cone", "22",
                  "--layers", "--frames", "2", "--screenshot", path("layers.png")});
  ASSERT_EQ(v.status, 0) << v.err;
  RunResult r = vlight({"render", pkg(), "--pos", "0.04,-0.03,0.15", "--cone", "22", "--ambient", "0.25", "-q",
                  "-o", path("layers-ref.png")});
  ASSERT_EQ(r.status, 0) << r.err;
  Diff d = compare_png(path("layers.png"), path("layers-ref.png"), 4 * 64, 64);
  EXPECT_EQ(d.width, 5 * 64);
  EXPECT_LE(d.max_codes, 1);
}

// A tracker on loopback: the viewer shows the pose it sent (checked against `vlight render`),
// first after a storm of 10,000 random and malformed packets, which are counted and ignored.
void tracker_run(View* self, const std::string& tag, bool storm) {
  const std::string shot = View::path("osc-" + tag + ".png");
  Child c = spawn({"view", View::path("s.vlight"), "--methods", "knn:4", "--osc", "0",
                   "--frames", "400", "--ambient", "0.25", "--screenshot", shot, "--json"});
  ASSERT_GT(c.pid, 0);
  const std::string line = read_line(c.err);
  const auto at = line.rfind(':');
  ASSERT_NE(line.find("listening for /vlight/light on 127.0.0.1:"), std::string::npos) << line;
  const int port = std::atoi(line.c_str() + at + 1);
  ASSERT_GT(port, 0) << line;
  UdpSender udp(port);
  if (storm) {
    std::mt19937 r(seed());
    std::uniform_int_distribution<int> byte(0, 255), len(0, 120), kind(0, 5);
    for (int i = 0; i < 10000; ++i) {
      std::vector<char> b;
      switch (kind(r)) {
        case 0: b.resize(len(r)); for (char& ch : b) ch = char(byte(r)); break;
        case 1: b = osc_message("/vlight/light", {0, 0, 0.1f, 0, 0, 1}); b.resize(b.size() / 2); break;
        case 2: b = osc_message("/vlight/object", {0, 0, 0.1f, 0, 0, 1}); break;
        case 3: b = osc_message("/vlight/light", {0, 0, NAN, 0, 0, 1}); break;
        case 4: b = osc_message("/vlight/light", {0, 0, 0.1f, 0, 0}); break;
        default: b = osc_message("/vlight/light", {0, 0, 0.1f, 0, 0, 0}); break;  // zero direction
      }
      udp.send(b);
    }
  }
  const auto good = osc_message("/vlight/light", {0.05f, 0.02f, 0.12f, -0.1f, 0.0f, 1.0f, 26.0f});
  RunResult run = finish(c, [&] { udp.send(good); });
  ASSERT_EQ(run.status, 0) << run.err;
  auto j = nlohmann::json::parse(run.out);
  const auto& last = j["last"];
  EXPECT_EQ(last["pose_source"], "osc");
  EXPECT_NEAR(double(last["position"][0]), 0.05, 1e-4);
  EXPECT_NEAR(double(last["position"][2]), 0.12, 1e-4);
  EXPECT_NEAR(double(last["cone_deg"]), 26.0, 1e-9);
  EXPECT_GE(int(last["osc"]["good"]), 1);
  if (storm) {
    // Loopback may drop some of a burst; most arrive, and every one that does is refused.
    EXPECT_GE(int(last["osc"]["malformed"]), 1000) << last.dump();
    std::printf("[ osc storm ] %d of 10000 malformed packets received and ignored\n", int(last["osc"]["malformed"]));
  }
  const glm::dvec3 d = glm::normalize(glm::dvec3(-0.1, 0.0, 1.0));
  char dir[128];
  std::snprintf(dir, sizeof(dir), "%.9f,%.9f,%.9f", d.x, d.y, d.z);
  const std::string ref = View::path("osc-ref-" + tag + ".png");
  RunResult r = vlight({"render", View::path("s.vlight"), "--pos", "0.05,0.02,0.12", "--dir", dir,
                  "--cone", "26", "--ambient", "0.25", "-q", "-o", ref});
  ASSERT_EQ(r.status, 0) << r.err;
  Diff diff = compare_png(shot, ref);
  EXPECT_LE(diff.max_codes, 1);
  (void)self;
}

TEST_F(View, TrackerPoseIsShown) {
  NEED_DISPLAY();
  tracker_run(this, "plain", false);
}

TEST_F(View, TrackerStormIsCountedAndTheViewerStillAnswers) {
  NEED_DISPLAY();
  tracker_run(this, "storm", true);
}

}  // namespace
}  // namespace vlight::test
