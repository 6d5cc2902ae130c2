// Real photographs: ingest the rti-icon RTI capture (72 JPEGs + dirs.lp, ../shared/datasets),
// check the package, and measure leave-one-out relighting accuracy: each photograph predicted
// from the other 71, PSNR on 8-bit sRGB. Skipped when the dataset is absent.
#include <gtest/gtest.h>

#include <cstdio>
#include <map>

#include "image_metrics.h"
#include "test_support.h"
#include "vlight/capture/ingest.h"
#include "vlight/lightfield/blend.h"
#include "vlight/lightfield/interpolants.h"
#include "vlight/lightfield/package.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
namespace fs = std::filesystem;

// Asserted mean leave-one-out PSNR (8-bit sRGB); measured values are printed and in the README.
// Measured: nearest 26.59 dB, knn:4 29.49 dB, delaunay 32.07 dB.
constexpr double kMinKnnDb = 28.5;
constexpr double kMinDelaunayDb = 31.0;

TEST(RtiIcon, IngestCheckAndLeaveOneOut) {
  const fs::path data = fs::path(VLIGHT_SHARED_DIR) / "datasets/rti-icon";
  if (!fs::exists(data / "dirs.lp")) GTEST_SKIP() << data << " is absent";
  TempDir dir;
  capture::IngestOptions o;
  o.folder = data;
  o.lp = data / "dirs.lp";
  o.progress = false;
  auto r = capture::ingest(o, dir / "icon.vlight");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->images, 72);
  EXPECT_TRUE(r->warnings.empty());
  EXPECT_TRUE(check_package(dir / "icon.vlight").empty());
  auto pkg = Package::open(dir / "icon.vlight");
  ASSERT_TRUE(pkg.ok());
  const auto& lights = pkg->manifest().lights;
  const int n = int(lights.size());
  std::map<std::string, double> mean;
  for (const char* method : {"nearest", "knn:4", "delaunay"}) {
    double sum = 0;
    for (int held = 0; held < n; ++held) {
      std::vector<LightSample> rest;
      std::vector<int> original;
      for (int i = 0; i < n; ++i)
        if (i != held) rest.push_back(lights[i]), original.push_back(i);
      auto grid = LightGrid::build(pkg->manifest().domain, rest);
      ASSERT_TRUE(grid.ok());
      auto interp = make_interpolant(*grid, *parse_method(method));
      VirtualLight l;
      l.position = lights[held].direction;  // directional: the light's direction from the object
      l.direction = -l.position;
      Weights w;
      interp->weights(grid->query(l), &w);
      ASSERT_GE(w.count, 1);
      std::vector<BlendInput> in;
      for (const auto& x : w) {
        BlendInput b;
        b.pixels = (*pkg->image(original[x.sample]))->pixels.data();
        b.weight[0] = b.weight[1] = b.weight[2] = float(x.weight);
        in.push_back(b);
      }
      const Camera& c = pkg->manifest().camera;
      Image predicted(c.width, c.height, 3);
      blend(in.data(), int(in.size()), predicted.pixels.size(), predicted.pixels.data());
      sum += psnr_srgb8(predicted, to_float(**pkg->image(held)));
    }
    mean[method] = sum / n;
    std::printf("rti-icon leave-one-out (%d photographs, 402x395): %-9s mean %.2f dB (8-bit sRGB)\n",
                n, method, mean[method]);
  }
  EXPECT_GT(mean["knn:4"], kMinKnnDb);
  EXPECT_GT(mean["delaunay"], kMinDelaunayDb);
  EXPECT_GT(mean["delaunay"], mean["nearest"] + 4.0);
}

}  // namespace
}  // namespace vlight::test
