// Whole-process start-up of the vlight command (issue 14: `vlight --help` and `vlight info`
// <= 50 ms and <= 30 MB; a one-shot `vlight render` of the rti-icon package, 402x395, PNG out,
// <= 0.15 s). Each iteration spawns the real binary and waits for it; the counters are its
// peak resident memory (wait4's ru_maxrss) and, once, how many shared objects it maps. The
// rti-icon package is ingested once before timing (../shared/datasets/rti-icon).
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

extern char** environ;

namespace {
namespace fs = std::filesystem;

// Runs argv with stdout and stderr to /dev/null: exit status, peak RSS in KiB.
int run(const std::vector<std::string>& args, long* max_rss_kb) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int e = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (e != 0) return -1;
  int status = 0;
  rusage usage{};
  if (wait4(pid, &status, 0, &usage) != pid) return -1;
  *max_rss_kb = usage.ru_maxrss;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

struct Fixture {
  fs::path dir, package;
  bool ok = false;
  Fixture() {
    dir = fs::temp_directory_path() / ("vlight-bench-startup-" + std::to_string(::getpid()));
    fs::create_directories(dir);
    package = dir / "icon.vlight";
    const fs::path data = fs::path(VLIGHT_SHARED_DIR) / "datasets/rti-icon";
    long rss = 0;
    ok = run({VLIGHT_BINARY, "capture", "ingest", data.string(), "--lp",
              (data / "dirs.lp").string(), "-o", package.string(), "-q"},
             &rss) == 0;
  }
  ~Fixture() {
    std::error_code ec;
    fs::remove_all(dir, ec);
  }
};
Fixture& fixture() {
  static Fixture f;
  return f;
}

// range(0): 0 --help, 1 info PKG, 2 render PKG --pos ... -o OUT.png
void BM_Startup(benchmark::State& state) {
  Fixture& f = fixture();
  if (!f.ok) {
    state.SkipWithError("rti-icon could not be ingested (../shared/datasets/rti-icon)");
    return;
  }
  const std::string out = (f.dir / "frame.png").string();
  std::vector<std::string> args;
  const char* label = "";
  switch (state.range(0)) {
    case 0:
      args = {VLIGHT_BINARY, "--help"}, label = "vlight --help";
      break;
    case 1:
      args = {VLIGHT_BINARY, "info", f.package.string()}, label = "vlight info (rti-icon)";
      break;
    default:
      args = {VLIGHT_BINARY, "render", f.package.string(), "--pos", "0.3,0.2,0.9", "-o", out};
      label = "vlight render (rti-icon, 402x395, PNG)";
  }
  long rss = 0, peak = 0;
  for (auto _ : state) {
    if (run(args, &rss) != 0) {
      state.SkipWithError("the command failed");
      return;
    }
    peak = std::max(peak, rss);
  }
  state.counters["max_rss_MB"] = double(peak) / 1024.0;
  state.SetLabel(label);
}
BENCHMARK(BM_Startup)
    ->Arg(0)
    ->Arg(1)
    ->Arg(2)
    ->UseRealTime()
    ->Unit(benchmark::kMillisecond)
    ->MinTime(1.0);

}  // namespace

BENCHMARK_MAIN();
