#include "vlight/capture/ingest.h"

#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <limits>

#include "test_support.h"
#include "vlight/interop/lp.h"
#include "vlight/lightfield/image.h"
#include "vlight/lightfield/package.h"

namespace vlight::test {
namespace {
using namespace vlight::capture;
namespace fs = std::filesystem;

// A folder of n 8-bit sRGB PNG photographs (value 40 + 20 i in every channel) and a .lp file.
void make_folder(const fs::path& dir, int n, int w = 16, int h = 12) {
  fs::create_directories(dir);
  std::vector<interop::LpEntry> lp;
  for (int i = 0; i < n; ++i) {
    std::vector<uint8_t> px(size_t(w) * h * 3, uint8_t(40 + 20 * i));
    char name[32];
    std::snprintf(name, sizeof(name), "img%02d.png", i);
    ASSERT_TRUE(lightfield::write_png8(dir / name, w, h, 3, px).ok());
    const double a = 0.4 * i;
    lp.push_back({name, glm::normalize(glm::dvec3(0.5 * std::cos(a), 0.5 * std::sin(a), 0.8)), 0});
  }
  ASSERT_TRUE(interop::write_lp(dir / "dirs.lp", lp).ok());
}

IngestOptions lp_options(const fs::path& dir) {
  IngestOptions o;
  o.folder = dir;
  o.lp = dir / "dirs.lp";
  o.progress = false;
  return o;
}

double srgb_to_linear(double v) {
  return v <= 0.04045 ? v / 12.92 : std::pow((v + 0.055) / 1.055, 2.4);
}

std::vector<std::string> checksums(const fs::path& pkg) {
  auto p = lightfield::Package::open(pkg);
  EXPECT_TRUE(p.ok());
  std::vector<std::string> s;
  for (const auto& l : p->manifest().lights) s.push_back(l.sha256);
  return s;
}

TEST(Ingest, PhotographsAndLpBecomeADirectionalPackage) {
  TempDir dir;
  make_folder(dir / "photos", 5);
  auto r = ingest(lp_options(dir / "photos"), dir / "p.vlight");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->images, 5);
  EXPECT_TRUE(lightfield::check_package(dir / "p.vlight").empty());
  auto pkg = lightfield::Package::open(dir / "p.vlight");
  ASSERT_TRUE(pkg.ok());
  const auto& m = pkg->manifest();
  EXPECT_EQ(m.domain.kind, lightfield::DomainKind::kDirectional);
  EXPECT_EQ(m.camera.width, 16);
  // RTI (x right, y up, z to the camera) -> rig (x right, y down, z forward).
  auto lp = interop::read_lp(dir / "photos/dirs.lp");
  EXPECT_NEAR(glm::length(m.lights[3].direction - interop::rti_to_rig(lp->entries[3].direction)), 0,
              1e-12);
  // sRGB code 100 -> scene-linear.
  auto img = pkg->image(3);
  ASSERT_TRUE(img.ok());
  EXPECT_NEAR(lightfield::half_to_float((*img)->pixels[0]), srgb_to_linear(100 / 255.0), 1e-3);
  EXPECT_FALSE(fs::exists(dir / ".p.vlight.ingest"));  // the work directory is gone
}

TEST(Ingest, BadPhotographsAreReportedByNameAndNothingIsWritten) {
  TempDir dir;
  make_folder(dir / "photos", 5);
  std::ofstream(dir / "photos/img01.png", std::ios::binary) << "\x89PNG\r\n\x1a\n garbage";
  std::vector<uint8_t> small(8 * 8 * 3, 128);
  ASSERT_TRUE(lightfield::write_png8(dir / "photos/img03.png", 8, 8, 3, small).ok());
  auto r = ingest(lp_options(dir / "photos"), dir / "p.vlight");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("2 bad photographs"), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("img01.png: "), std::string::npos) << r.message();
  EXPECT_NE(r.message().find("img03.png: 8x8x3, but img00.png is 16x12x3"), std::string::npos)
      << r.message();
  EXPECT_FALSE(fs::exists(dir / "p.vlight"));
  // A corrupt JPEG, too.
  std::ofstream(dir / "photos/img02.jpg", std::ios::binary) << "\xff\xd8\xff\xe0 not really a jpeg";
  std::string lp = "3\nimg00.png 0 0 1\nimg02.jpg 0.6 0 0.8\nimg04.png 0 0.6 0.8\n";
  std::ofstream(dir / "photos/three.lp") << lp;
  IngestOptions o = lp_options(dir / "photos");
  o.lp = dir / "photos/three.lp";
  r = ingest(o, dir / "p.vlight");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.message().find("img02.jpg"), std::string::npos) << r.message();
  EXPECT_FALSE(fs::exists(dir / "p.vlight"));
  // With skip_bad the rest is packaged and the bad ones are named.
  o.skip_bad = true;
  r = ingest(o, dir / "p.vlight");
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_EQ(r->images, 2);
  ASSERT_EQ(r->skipped.size(), 1u);
  EXPECT_EQ(r->skipped[0].rfind("img02.jpg: ", 0), 0u);
  EXPECT_TRUE(lightfield::check_package(dir / "p.vlight").empty());
}

TEST(Ingest, InterruptedAndRunAgainReusesFinishedImagesAndGivesTheSamePackage) {
  TempDir dir;
  make_folder(dir / "photos", 12);
  IngestOptions o = lp_options(dir / "photos");
  o.on_image = [](int done, int) { return done < 4; };
  auto first = ingest(o, dir / "p.vlight");
  ASSERT_FALSE(first.ok());
  EXPECT_NE(first.message().find("interrupted"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "p.vlight"));
  o.on_image = nullptr;
  auto resumed = ingest(o, dir / "p.vlight");
  ASSERT_TRUE(resumed.ok()) << resumed.message();
  EXPECT_GE(resumed->reused, 4);
  EXPECT_LT(resumed->reused, 12);
  auto fresh = ingest(o, dir / "fresh.vlight");
  ASSERT_TRUE(fresh.ok());
  EXPECT_EQ(fresh->reused, 0);
  EXPECT_EQ(checksums(dir / "p.vlight"), checksums(dir / "fresh.vlight"));
  // A changed option invalidates the finished work.
  o.on_image = [](int done, int) { return done < 4; };
  (void)ingest(o, dir / "q.vlight");
  o.on_image = nullptr;
  o.max_size = 8;
  auto changed = ingest(o, dir / "q.vlight");
  ASSERT_TRUE(changed.ok());
  EXPECT_EQ(changed->reused, 0);
}

TEST(Ingest, CsvPlanAmbientCropAndResize) {
  TempDir dir;
  make_folder(dir / "photos", 4);
  std::ofstream(dir / "photos/lights.csv") << "file,x,y,z\nimg00.png,0,0,0\nimg01.png,0.1,0,0\n"
                                              "img02.png,0,0.1,0\nimg03.png,0.1,0.1,0\n";
  std::vector<uint8_t> dark(16 * 12 * 3, 40);
  ASSERT_TRUE(lightfield::write_png8(dir / "dark.png", 16, 12, 3, dark).ok());
  IngestOptions o;
  o.folder = dir / "photos";
  o.csv = dir / "photos/lights.csv";
  o.ambient = dir / "dark.png";
  o.crop = std::array<int, 4>{2, 2, 12, 8};
  o.max_size = 6;
  o.progress = false;
  auto r = ingest(o, dir / "c.vlight");
  ASSERT_TRUE(r.ok()) << r.message();
  auto pkg = lightfield::Package::open(dir / "c.vlight");
  ASSERT_TRUE(pkg.ok());
  EXPECT_EQ(pkg->manifest().camera.width, 6);
  EXPECT_EQ(pkg->manifest().camera.height, 4);
  EXPECT_EQ(pkg->manifest().domain.kind, lightfield::DomainKind::kPlanar);
  EXPECT_EQ(pkg->manifest().lights[3].position, glm::dvec3(0.1, 0.1, 0.0));
  // The dark frame (code 40) is subtracted: image 0 (code 40) becomes black.
  for (uint16_t h : (*pkg->image(0))->pixels) ASSERT_EQ(lightfield::half_to_float(h), 0.0f);
  EXPECT_NEAR(lightfield::half_to_float((*pkg->image(2))->pixels[0]),
              srgb_to_linear(80 / 255.0) - srgb_to_linear(40 / 255.0), 1e-3);
  ASSERT_TRUE(pkg->manifest().ambient.has_value());
  // A crop outside the photographs is refused.
  o.crop = std::array<int, 4>{10, 0, 10, 4};
  EXPECT_FALSE(ingest(o, dir / "d.vlight").ok());
  // ... also when X + W overflows an int (it once passed the check and read out of bounds).
  o.crop = std::array<int, 4>{std::numeric_limits<int>::max(), 0, 2, 1};
  auto overflow = ingest(o, dir / "d.vlight");
  ASSERT_FALSE(overflow.ok());
  EXPECT_NE(overflow.message().find("crop"), std::string::npos) << overflow.message();
  // A plan: photographs in file-name order.
  std::ofstream(dir / "plan.json") << R"({"format": "vlight.plan", "version": 1, "lights": [
      {"id": 0, "position": [0, 0, 0]}, {"id": 1, "position": [0.2, 0, 0]},
      {"id": 2, "position": [0, 0.2, 0]}, {"id": 3, "position": [0.2, 0.2, 0]}]})";
  IngestOptions p;
  p.folder = dir / "photos";
  p.plan = dir / "plan.json";
  p.progress = false;
  auto rp = ingest(p, dir / "plan.vlight");
  ASSERT_TRUE(rp.ok()) << rp.message();
  EXPECT_EQ(rp->images, 4);
}

TEST(Ingest, OptionsCheckNamesTheField) {
  TempDir dir;
  IngestOptions o;
  o.folder = dir.path();
  EXPECT_NE(o.check().message().find("exactly one of"), std::string::npos);
  o.lp = "x.lp";
  o.csv = "y.csv";
  EXPECT_FALSE(o.check().ok());
  o.csv.clear();
  o.crop = std::array<int, 4>{0, 0, 0, 5};
  EXPECT_NE(o.check().message().find("crop"), std::string::npos);
  o.folder = dir / "nope";
  EXPECT_NE(o.check().message().find("is not a folder"), std::string::npos);
}

}  // namespace
}  // namespace vlight::test
