// Helpers shared by the test binaries.
#pragma once

#include <unistd.h>

#include <filesystem>
#include <random>
#include <string>

namespace vlight::test {

unsigned seed();  // the run's random seed (VLIGHT_TEST_SEED)
inline std::mt19937 rng() { return std::mt19937(seed()); }

// A fresh, empty directory under the system temp dir, removed when the object dies.
class TempDir {
 public:
  TempDir() {
    auto base = std::filesystem::temp_directory_path();
    char name[64];
    static int counter = 0;
    std::snprintf(name, sizeof(name), "vlight-test-%d-%d", int(::getpid()), counter++);
    path_ = base / name;
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::remove_all(path_, ec);
  }
  const std::filesystem::path& path() const { return path_; }
  std::filesystem::path operator/(const std::string& s) const { return path_ / s; }

 private:
  std::filesystem::path path_;
};

}  // namespace vlight::test
