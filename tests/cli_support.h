// Running the `vlight` binary from a test binary (its target defines VLIGHT_BINARY): the
// command-line suites (tests/apps, tests/reliability) share the runner and the small package.
#pragma once

#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>

#include "test_support.h"

namespace vlight::test {

struct CliRun {
  int status = -1;
  std::string out, err;
};

inline std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

// Runs `PREFIX vlight ARGS` through sh, stdout and stderr captured apart, stdin empty: ARGS a
// shell command line, PREFIX environment assignments ("VAR=1") or shell commands ending in ';'
// (a file-size limit) for the run.
inline CliRun vlight(const std::string& args, const std::string& prefix = "") {
  static int n = 0;
  const std::filesystem::path dir = std::filesystem::temp_directory_path();
  const std::string stem = "vlight-cli-" + std::to_string(::getpid()) + "-" + std::to_string(n++);
  const std::filesystem::path out = dir / (stem + ".out"), err = dir / (stem + ".err");
  const std::string cmd = prefix + " " + VLIGHT_BINARY + " " + args + " >" + out.string() + " 2>" +
                          err.string() + " </dev/null";
  const int raw = std::system(cmd.c_str());
  CliRun r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : 128 + WTERMSIG(raw);
  r.out = slurp(out);
  r.err = slurp(err);
  std::filesystem::remove(out);
  std::filesystem::remove(err);
  return r;
}

// A suite sharing one synthesised package (3x3 lights at 0.2 m, 48x36 pixels, from
// plan.json) in a directory of its own.
class SmallPackageSuite : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new TempDir();
    CliRun plan = vlight("capture plan --levels 3x3@0.2 -o " + (*dir_ / "plan.json").string());
    ASSERT_EQ(plan.status, 0) << plan.err;
    CliRun synth = vlight("capture synth --plan " + (*dir_ / "plan.json").string() +
                          " --size 48x36 -q -o " + (*dir_ / "s.vlight").string());
    ASSERT_EQ(synth.status, 0) << synth.err;
  }
  static void TearDownTestSuite() {
    delete dir_;
    dir_ = nullptr;
  }
  static std::string pkg() { return (*dir_ / "s.vlight").string(); }
  static std::filesystem::path path(const std::string& s) { return *dir_ / s; }
  static inline TempDir* dir_ = nullptr;
};

}  // namespace vlight::test
