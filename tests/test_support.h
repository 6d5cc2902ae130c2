// Helpers shared by the test binaries.
#pragma once

#include <unistd.h>

#include <cmath>
#include <cstdio>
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

// A UV sphere of radius `r` (metres) centred at the origin, as an OBJ file: the geometry-based
// modes' analytic test object (its silhouette's radius is within r (1 - cos(pi / segments))).
inline void write_sphere_obj(const std::filesystem::path& file, double r, int rings = 64,
                             int segments = 128) {
  std::FILE* f = std::fopen(file.c_str(), "w");
  if (!f) return;
  const double pi = 3.14159265358979323846;
  for (int i = 0; i <= rings; ++i)
    for (int j = 0; j < segments; ++j) {
      const double th = pi * i / rings, ph = 2 * pi * j / segments;
      std::fprintf(f, "v %.9g %.9g %.9g\n", r * std::sin(th) * std::cos(ph), r * std::cos(th),
                   r * std::sin(th) * std::sin(ph));
    }
  auto idx = [&](int i, int j) { return i * segments + (j % segments) + 1; };
  for (int i = 0; i < rings; ++i)
    for (int j = 0; j < segments; ++j)
      std::fprintf(f, "f %d %d %d\nf %d %d %d\n", idx(i, j), idx(i + 1, j), idx(i + 1, j + 1),
                   idx(i, j), idx(i + 1, j + 1), idx(i, j + 1));
  std::fclose(f);
}

}  // namespace vlight::test
