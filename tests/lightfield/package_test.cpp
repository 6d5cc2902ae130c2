#include "vlight/lightfield/package.h"

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "lightfield_fixtures.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
namespace fs = std::filesystem;

std::string read_file(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), {});
}
void write_file(const fs::path& p, const std::string& s) {
  std::ofstream out(p, std::ios::binary);
  out << s;
}
nlohmann::json read_json(const fs::path& p) { return nlohmann::json::parse(read_file(p)); }
void write_json(const fs::path& p, const nlohmann::json& j) { write_file(p, j.dump(2)); }

// True if some problem's field and message contain the given texts.
bool has_problem(const std::vector<Problem>& ps, const std::string& field,
                 const std::string& what) {
  for (const auto& p : ps)
    if (p.field.find(field) != std::string::npos && p.what.find(what) != std::string::npos)
      return true;
  return false;
}
std::string dump(const std::vector<Problem>& ps) {
  std::string s;
  for (const auto& p : ps) s += p.to_string() + "\n";
  return s;
}

class PackageTest : public ::testing::Test {
 protected:
  void SetUp() override {
    pkg_ = dir_ / "a.vlight";
    images_ = write_test_package(pkg_, grid_positions(3, 0.1), 16, 12, /*ambient=*/true);
  }
  TempDir dir_;
  fs::path pkg_;
  std::vector<Image> images_;
};

TEST_F(PackageTest, RoundTripPreservesManifestAndImages) {
  EXPECT_TRUE(check_package(pkg_).empty()) << dump(check_package(pkg_));
  auto pkg = Package::open(pkg_);
  ASSERT_TRUE(pkg.ok()) << pkg.message();
  const Manifest& m = pkg->manifest();
  ASSERT_EQ(m.lights.size(), 9u);
  EXPECT_EQ(m.camera.width, 16);
  EXPECT_EQ(m.camera.height, 12);
  EXPECT_EQ(m.domain.kind, DomainKind::kPlanar);
  EXPECT_TRUE(m.ambient.has_value());
  auto expected = grid_positions(3, 0.1);
  for (int i = 0; i < 9; ++i) {
    EXPECT_EQ(m.lights[i].position, expected[i]);
    EXPECT_EQ(m.lights[i].file, "images/000" + std::to_string(i) + ".exr");
    EXPECT_EQ(m.lights[i].sha256.size(), 64u);
    auto img = pkg->image(i);
    ASSERT_TRUE(img.ok()) << img.message();
    ASSERT_EQ((*img)->pixels.size(), images_[i].pixels.size());
    for (size_t j = 0; j < images_[i].pixels.size(); ++j)  // half precision: 2^-11 relative
      ASSERT_NEAR(half_to_float((*img)->pixels[j]), images_[i].pixels[j], 1e-3);
  }
  // The manifest re-serialises to the same text.
  Manifest again;
  auto problems = parse_manifest(manifest_to_json(m), "x", &again);
  EXPECT_TRUE(problems.empty()) << dump(problems);
  EXPECT_EQ(manifest_to_json(again), manifest_to_json(m));
  EXPECT_EQ(read_file(pkg_ / "manifest.json"), manifest_to_json(m));
}

// Issue 14: the image cache keeps at most its budget of light images between frames, the least
// recently used dropped first, nothing while a frame is in flight; a dropped image reads back
// the same; a score picks what goes instead (the viewer: the farthest from the light).
TEST_F(PackageTest, ACacheBudgetDropsTheLeastRecentlyUsedBetweenFrames) {
  auto pkg = Package::open(pkg_);
  ASSERT_TRUE(pkg.ok()) << pkg.message();
  const uint64_t one = pkg->image_bytes();
  EXPECT_EQ(one, 16u * 12u * 6u);
  EXPECT_EQ(pkg->cache_budget(), 0u);  // none: everything kept, as before
  for (int i = 0; i < 9; ++i) ASSERT_TRUE(pkg->image(i).ok());
  EXPECT_EQ(pkg->cache_bytes(), 9 * one);
  {
    const Package::FrameScope frame(*pkg);
    pkg->set_cache_budget(2 * one);  // a frame is in flight: nothing goes yet
    EXPECT_EQ(pkg->cache_bytes(), 9 * one);
    EXPECT_EQ(pkg->evictions(), 0u);
    ASSERT_TRUE(pkg->image(4).ok());  // the most recently used, with 8
    ASSERT_TRUE(pkg->image(8).ok());
  }
  EXPECT_EQ(pkg->cache_bytes(), 2 * one);
  EXPECT_EQ(pkg->evictions(), 7u);
  for (int i = 0; i < 9; ++i) EXPECT_EQ(pkg->is_loaded(i), i == 4 || i == 8) << i;
  // A frame that needs three images holds all three until it ends.
  std::vector<const HalfImage*> held;
  {
    const Package::FrameScope frame(*pkg);
    for (int i : {0, 1, 2}) {
      auto img = pkg->image(i);
      ASSERT_TRUE(img.ok());
      held.push_back(*img);
    }
    EXPECT_EQ(pkg->cache_bytes(), 5 * one);
    for (const HalfImage* h : held) EXPECT_EQ(h->pixels.size(), 16u * 12u * 3u);
  }
  EXPECT_EQ(pkg->cache_bytes(), 2 * one);
  EXPECT_TRUE(pkg->is_loaded(1) && pkg->is_loaded(2));  // the two most recent
  // Read again after being dropped: the same pixels as a fresh package's.
  auto fresh = Package::open(pkg_);
  ASSERT_TRUE(fresh.ok());
  {
    const Package::FrameScope frame(*pkg);
    auto again = pkg->image(4);
    ASSERT_TRUE(again.ok());
    EXPECT_EQ((*again)->pixels, (*fresh->image(4))->pixels);
  }
  // By score: the lowest first (here the highest index is kept).
  pkg->set_cache_budget(0);
  for (int i = 0; i < 9; ++i) ASSERT_TRUE(pkg->image(i).ok());
  pkg->set_cache_budget(3 * one);  // no frame in flight: trimmed at once, least recent first
  EXPECT_EQ(pkg->cache_bytes(), 3 * one);
  for (int i = 0; i < 9; ++i) ASSERT_TRUE(pkg->image(i).ok());
  pkg->trim([](int i) { return double(i); });
  for (int i = 0; i < 9; ++i) EXPECT_EQ(pkg->is_loaded(i), i >= 6) << i;
  EXPECT_GE(default_cache_budget(), uint64_t(256) << 20);
}

TEST_F(PackageTest, DirectionalDomainRoundTrip) {
  Manifest m = test_manifest(grid_positions(2, 1.0), 8, 8);
  m.domain.kind = DomainKind::kDirectional;
  m.domain.object_center = {0, 0, 0};
  for (size_t i = 0; i < m.lights.size(); ++i)
    m.lights[i].direction =
        glm::normalize(glm::dvec3(m.lights[i].position.x, m.lights[i].position.y, -1.0));
  auto w = PackageWriter::begin(dir_ / "d.vlight", m);
  ASSERT_TRUE(w.ok());
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(w->add_image(i, test_image(8, 8, i)).ok());
  ASSERT_TRUE(w->commit().ok());
  auto pkg = Package::open(dir_ / "d.vlight");
  ASSERT_TRUE(pkg.ok()) << pkg.message();
  EXPECT_EQ(pkg->manifest().domain.kind, DomainKind::kDirectional);
  for (int i = 0; i < 4; ++i)
    EXPECT_NEAR(glm::length(pkg->manifest().lights[i].direction - m.lights[i].direction), 0, 1e-12);
  EXPECT_TRUE(check_package(dir_ / "d.vlight").empty());
}

TEST_F(PackageTest, DepthMapRoundTripsAndIsChecked) {
  const fs::path d = dir_ / "depth.vlight";
  auto writer = PackageWriter::begin(d, test_manifest(grid_positions(2, 0.1), 8, 6));
  ASSERT_TRUE(writer.ok());
  for (int i = 0; i < 4; ++i) ASSERT_TRUE(writer->add_image(i, test_image(8, 6, i)).ok());
  Image depth(8, 6, 1);
  for (size_t p = 0; p < depth.size(); ++p)
    depth.pixels[p] = p == 5 ? NAN : 1.5f + 0.01f * float(p);
  ASSERT_TRUE(writer->set_depth(depth).ok());
  ASSERT_TRUE(writer->commit().ok());
  EXPECT_TRUE(check_package(d).empty()) << dump(check_package(d));
  auto pkg = Package::open(d);
  ASSERT_TRUE(pkg.ok());
  ASSERT_TRUE(pkg->manifest().depth.has_value());
  auto map = pkg->depth();
  ASSERT_TRUE(map.ok());
  ASSERT_NE(*map, nullptr);
  EXPECT_NEAR(half_to_float((*map)->pixels[3 * 7]), 1.57f, 1e-3f);
  EXPECT_EQ(half_to_float((*map)->pixels[3 * 5]), 0.0f);  // NaN stored as "no surface"
  // A package without one says so; a damaged one is reported under "depth".
  auto plain = Package::open(pkg_);
  ASSERT_TRUE(plain.ok());
  EXPECT_EQ(*plain->depth(), nullptr);
  std::ofstream(d / "depth.exr", std::ios::binary | std::ios::app) << "x";
  auto ps = check_package(d);
  EXPECT_TRUE(has_problem(ps, "depth", "")) << dump(ps);
}

TEST_F(PackageTest, MissingFileIsReported) {
  fs::remove(pkg_ / "images/0004.exr");
  auto ps = check_package(pkg_);
  EXPECT_TRUE(has_problem(ps, "lights[4].file", "missing file")) << dump(ps);
  EXPECT_EQ(ps[0].file, "images/0004.exr");
  auto pkg = Package::open(pkg_);
  ASSERT_FALSE(pkg.ok());
  EXPECT_NE(pkg.message().find("images/0004.exr"), std::string::npos) << pkg.message();
  EXPECT_NE(pkg.message().find("missing file"), std::string::npos);
}

TEST_F(PackageTest, WrongChecksumIsReported) {
  auto j = read_json(pkg_ / "manifest.json");
  j["lights"][2]["sha256"] = std::string(64, 'a');
  write_json(pkg_ / "manifest.json", j);
  auto ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].field, "lights[2].sha256");
  EXPECT_EQ(ps[0].what, "does not match the file");
}

TEST_F(PackageTest, ChangedImageBytesAreReported) {
  std::string bytes = read_file(pkg_ / "images/0001.exr");
  bytes[bytes.size() - 5] ^= 0x55;
  write_file(pkg_ / "images/0001.exr", bytes);
  auto ps = check_package(pkg_);
  EXPECT_TRUE(has_problem(ps, "lights[1].sha256", "does not match")) << dump(ps);
}

TEST_F(PackageTest, TruncatedExrIsReported) {
  std::string bytes = read_file(pkg_ / "images/0003.exr");
  write_file(pkg_ / "images/0003.exr", bytes.substr(0, bytes.size() / 2));
  auto ps = check_package(pkg_);
  EXPECT_TRUE(has_problem(ps, "lights[3].bytes", "truncated")) << dump(ps);
  EXPECT_TRUE(has_problem(ps, "lights[3].sha256", "does not match")) << dump(ps);
  EXPECT_TRUE(has_problem(ps, "lights[3].file", "")) << dump(ps);
  auto pkg = Package::open(pkg_);
  ASSERT_FALSE(pkg.ok());
  EXPECT_NE(pkg.message().find("truncated"), std::string::npos) << pkg.message();
}

TEST_F(PackageTest, TruncatedExrWithMatchingManifestFailsToDecode) {
  // Someone truncated the file and "fixed" the manifest: decoding still catches it.
  std::string bytes = read_file(pkg_ / "images/0003.exr");
  write_file(pkg_ / "images/0003.exr", bytes.substr(0, bytes.size() * 2 / 3));
  auto j = read_json(pkg_ / "manifest.json");
  j["lights"][3]["bytes"] = fs::file_size(pkg_ / "images/0003.exr");
  j["lights"][3]["sha256"] = *sha256_file(pkg_ / "images/0003.exr");
  write_json(pkg_ / "manifest.json", j);
  auto ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].field, "lights[3].file");
  auto pkg = Package::open(pkg_);
  ASSERT_TRUE(pkg.ok());
  EXPECT_FALSE(pkg->image(3).ok());
}

TEST_F(PackageTest, WrongDimensionsAreReported) {
  ASSERT_TRUE(write_exr(pkg_ / "images/0005.exr", test_image(8, 8, 5)).ok());
  auto j = read_json(pkg_ / "manifest.json");
  j["lights"][5]["bytes"] = fs::file_size(pkg_ / "images/0005.exr");
  j["lights"][5]["sha256"] = *sha256_file(pkg_ / "images/0005.exr");
  write_json(pkg_ / "manifest.json", j);
  auto ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].field, "lights[5].file");
  EXPECT_NE(ps[0].what.find("wrong dimensions 8x8, camera is 16x12"), std::string::npos);
  auto pkg = Package::open(pkg_);
  ASSERT_TRUE(pkg.ok());
  auto img = pkg->image(5);
  ASSERT_FALSE(img.ok());
  EXPECT_NE(img.message().find("16x12"), std::string::npos);
}

TEST_F(PackageTest, NanPositionIsReported) {
  // As Python's json module writes it, and as a string.
  std::string text = read_file(pkg_ / "manifest.json");
  auto j = read_json(pkg_ / "manifest.json");
  j["lights"][6]["position"][1] = "NaN-placeholder";
  std::string s = j.dump(2);
  s.replace(s.find("\"NaN-placeholder\""), 17, "NaN");
  write_file(pkg_ / "manifest.json", s);
  auto ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].field, "lights[6].position[1]");
  EXPECT_EQ(ps[0].what, "not a finite number");
  EXPECT_EQ(ps[0].file, "manifest.json");

  j["lights"][6]["position"][1] = "nan";
  write_json(pkg_ / "manifest.json", j);
  EXPECT_TRUE(has_problem(check_package(pkg_), "lights[6].position[1]", "not a finite number"));
  write_file(pkg_ / "manifest.json", text);
  EXPECT_TRUE(check_package(pkg_).empty());
}

TEST_F(PackageTest, DuplicatePositionsAreReported) {
  auto j = read_json(pkg_ / "manifest.json");
  j["lights"][7]["position"] = j["lights"][2]["position"];
  write_json(pkg_ / "manifest.json", j);
  auto ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].field, "lights[7].position");
  EXPECT_EQ(ps[0].what, "duplicates lights[2]");
}

TEST_F(PackageTest, HostileManifestsAreReportedNotCrashedOn) {
  auto j = read_json(pkg_ / "manifest.json");
  // A finite but absurd position.
  auto huge = j;
  huge["lights"][3]["position"][0] = 1e20;
  write_json(pkg_ / "manifest.json", huge);
  EXPECT_TRUE(has_problem(check_package(pkg_), "lights[3].position[0]", "beyond the limit"));
  // NaN in an optional field is not mistaken for its absence.
  std::string s = j.dump(2);
  s.replace(s.find("\"intensity\""), 0, "\"exposure\": NaN, ");
  write_file(pkg_ / "manifest.json", s);
  EXPECT_TRUE(has_problem(check_package(pkg_), "lights[0].exposure", "not a finite number"))
      << dump(check_package(pkg_));
  // Deep nesting anywhere (here in provenance) is refused before anything recurses over it.
  std::string deep = j.dump();
  std::string nest(200000, '[');
  nest += std::string(200000, ']');
  deep.replace(deep.rfind('}'), 1, ", \"provenance\": {\"x\": " + nest + "}}");
  write_file(pkg_ / "manifest.json", deep);
  auto ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_NE(ps[0].what.find("nested deeper"), std::string::npos);
  EXPECT_FALSE(Package::open(pkg_).ok());
}

TEST_F(PackageTest, DirectionalObjectCentreDefaultsToTheOrigin) {
  Manifest m = test_manifest({{0, 0, 0}}, 4, 4);
  m.domain.kind = DomainKind::kDirectional;
  m.lights[0].direction = {0, 0, -1};
  auto j = nlohmann::json::parse(manifest_to_json(m));
  j["domain"].erase("object_center");
  j["lights"][0]["sha256"] = std::string(64, '0');
  j["lights"][0]["file"] = "images/0000.exr";
  Manifest back;
  auto problems = parse_manifest(j.dump(), "m.json", &back);
  ASSERT_TRUE(problems.empty()) << dump(problems);
  EXPECT_EQ(back.domain.object_center, glm::dvec3(0.0));
  j["domain"]["type"] = "planar";
  j["lights"][0]["position"] = {0, 0, 0};
  problems = parse_manifest(j.dump(), "m.json", &back);
  ASSERT_TRUE(problems.empty()) << dump(problems);
  EXPECT_EQ(back.domain.object_center, glm::dvec3(0, 0, 1.8));
}

TEST_F(PackageTest, ZeroLightsAreReported) {
  auto j = read_json(pkg_ / "manifest.json");
  j["lights"] = nlohmann::json::array();
  write_json(pkg_ / "manifest.json", j);
  auto ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].field, "lights");
  EXPECT_NE(ps[0].what.find("no lights"), std::string::npos);
  EXPECT_FALSE(PackageWriter::begin(dir_ / "empty.vlight", test_manifest({}, 4, 4)).ok());
  EXPECT_FALSE(fs::exists(dir_ / "empty.vlight"));
}

TEST_F(PackageTest, NewerManifestVersionIsRefused) {
  auto j = read_json(pkg_ / "manifest.json");
  j["version"] = 2;
  j["lights"] = "something a future version means";
  write_json(pkg_ / "manifest.json", j);
  auto ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u) << dump(ps);
  EXPECT_EQ(ps[0].field, "version");
  EXPECT_NE(ps[0].what.find("newer than this vlight reads (1)"), std::string::npos);
  EXPECT_FALSE(Package::open(pkg_).ok());
}

TEST_F(PackageTest, SchemaProblemsNameTheirFields) {
  auto j = read_json(pkg_ / "manifest.json");
  j["format"] = "something.else";
  j["camera"]["fx"] = -1;
  j["lights"][0].erase("sha256");
  j["lights"][1]["file"] = "../outside.exr";
  j["domain"]["type"] = "spherical";
  write_json(pkg_ / "manifest.json", j);
  auto ps = check_package(pkg_);
  EXPECT_TRUE(has_problem(ps, "format", "expected 'vlight.dataset'")) << dump(ps);
  EXPECT_TRUE(has_problem(ps, "camera.fx", "must be > 0")) << dump(ps);
  EXPECT_TRUE(has_problem(ps, "lights[0].sha256", "missing")) << dump(ps);
  EXPECT_TRUE(has_problem(ps, "lights[1].file", "'..'")) << dump(ps);
  EXPECT_TRUE(has_problem(ps, "domain.type", "spherical")) << dump(ps);
  write_file(pkg_ / "manifest.json", "{\"format\": ");
  ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_NE(ps[0].what.find("not valid JSON"), std::string::npos);
  fs::remove(pkg_ / "manifest.json");
  ps = check_package(pkg_);
  ASSERT_EQ(ps.size(), 1u);
  EXPECT_EQ(ps[0].file, "manifest.json");
  EXPECT_EQ(ps[0].what, "missing file");
}

TEST_F(PackageTest, NonFinitePixelsAreReportedAndNeverReachTheBlend) {
  Image bad = test_image(16, 12, 8);
  bad.pixels[17] = NAN;
  // The writer refuses them...
  auto w = PackageWriter::begin(dir_ / "nan.vlight", test_manifest({{0, 0, 0}}, 16, 12));
  ASSERT_TRUE(w.ok());
  EXPECT_FALSE(w->add_image(0, bad).ok());
  // ...and a package made by someone else (vlight's write_exr writes NaN as 0) is reported and
  // sanitised on load.
  {
    auto out = OIIO::ImageOutput::create("openexr");
    ASSERT_TRUE(out);
    ASSERT_TRUE(out->open((pkg_ / "images/0008.exr").string(),
                          OIIO::ImageSpec(16, 12, 3, OIIO::TypeDesc::HALF)));
    ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, bad.pixels.data()));
    ASSERT_TRUE(out->close());
  }
  auto j = read_json(pkg_ / "manifest.json");
  j["lights"][8]["bytes"] = fs::file_size(pkg_ / "images/0008.exr");
  j["lights"][8]["sha256"] = *sha256_file(pkg_ / "images/0008.exr");
  write_json(pkg_ / "manifest.json", j);
  EXPECT_TRUE(has_problem(check_package(pkg_), "lights[8].file", "NaN"));
  auto pkg = Package::open(pkg_);
  ASSERT_TRUE(pkg.ok());
  auto img = pkg->image(8);
  ASSERT_TRUE(img.ok());
  for (uint16_t h : (*img)->pixels) ASSERT_TRUE(std::isfinite(half_to_float(h)));
}

TEST_F(PackageTest, WriterReplacesAnExistingPackageAtomically) {
  std::string before = read_file(pkg_ / "manifest.json");
  write_test_package(pkg_, grid_positions(2, 0.3), 16, 12);
  auto pkg = Package::open(pkg_);
  ASSERT_TRUE(pkg.ok());
  EXPECT_EQ(pkg->size(), 4);
  EXPECT_TRUE(check_package(pkg_).empty());
  // No temporary siblings are left behind.
  int entries = 0;
  for (auto& e : fs::directory_iterator(dir_.path())) (void)e, ++entries;
  EXPECT_EQ(entries, 1);
}

TEST_F(PackageTest, WriterRefusesToReplaceANonPackage) {
  fs::create_directories(dir_ / "precious");
  write_file(dir_ / "precious/notes.txt", "keep me");
  auto w = PackageWriter::begin(dir_ / "precious", test_manifest({{0, 0, 0}}, 4, 4));
  ASSERT_FALSE(w.ok());
  EXPECT_NE(w.message().find("not a vlight package"), std::string::npos);
  EXPECT_EQ(read_file(dir_ / "precious/notes.txt"), "keep me");
  // Someone else's manifest.json (a web app's, say) does not make it a package.
  write_file(dir_ / "precious/manifest.json", R"({"name": "my web app"})");
  EXPECT_FALSE(PackageWriter::begin(dir_ / "precious", test_manifest({{0, 0, 0}}, 4, 4)).ok());
  EXPECT_EQ(read_file(dir_ / "precious/notes.txt"), "keep me");
}

TEST_F(PackageTest, WriterRefusesBadLightCoordinates) {
  auto dup = PackageWriter::begin(dir_ / "dup.vlight", test_manifest({{0, 0, 0}, {0, 0, 0}}, 4, 4));
  ASSERT_FALSE(dup.ok());
  EXPECT_NE(dup.message().find("lights[1].position"), std::string::npos) << dup.message();
  EXPECT_FALSE(PackageWriter::begin(dir_ / "nan.vlight", test_manifest({{NAN, 0, 0}}, 4, 4)).ok());
  EXPECT_FALSE(fs::exists(dir_ / "dup.vlight"));
}

TEST_F(PackageTest, AbandonedWriterLeavesNothing) {
  {
    auto w = PackageWriter::begin(dir_ / "b.vlight", test_manifest(grid_positions(2, 0.1), 8, 8));
    ASSERT_TRUE(w.ok());
    ASSERT_TRUE(w->add_image(0, test_image(8, 8, 0)).ok());
    EXPECT_FALSE(w->commit().ok());  // three images missing
  }
  EXPECT_FALSE(fs::exists(dir_ / "b.vlight"));
  int entries = 0;
  for (auto& e : fs::directory_iterator(dir_.path())) (void)e, ++entries;
  EXPECT_EQ(entries, 1);  // only a.vlight
}

// The child half of WriteKilledMidwayLeavesNoPackage: runs only in a process that test starts
// (a fresh exec, so no thread pools are inherited across fork). Writes half a package, then
// SIGKILLs itself: no destructors, no clean-up.
TEST(PackageCrashChild, DISABLED_WritesHalfAPackageAndDies) {
  const char* dest = std::getenv("VLIGHT_CRASH_DEST");
  if (!dest) GTEST_SKIP() << "helper process of WriteKilledMidwayLeavesNoPackage";
  auto w = PackageWriter::begin(dest, test_manifest(grid_positions(4, 0.1), 32, 32));
  if (!w.ok()) ::_exit(3);
  for (int i = 0; i < 16; ++i) {
    if (!w->add_image(i, test_image(32, 32, i)).ok()) ::_exit(4);
    if (i == 7) ::kill(::getpid(), SIGKILL);
  }
  ::_exit(5);
}

// A package write killed midway leaves no package at the destination, and an existing package
// there untouched.
TEST_F(PackageTest, WriteKilledMidwayLeavesNoPackage) {
  for (bool existing : {false, true}) {
    fs::path dest = existing ? pkg_ : dir_ / "killed.vlight";
    std::string before = existing ? read_file(pkg_ / "manifest.json") : "";
    pid_t pid = ::fork();
    ASSERT_GE(pid, 0);
    if (pid == 0) {
      ::setenv("VLIGHT_CRASH_DEST", dest.c_str(), 1);
      ::execl("/proc/self/exe", "lightfield_tests", "--gtest_also_run_disabled_tests",
              "--gtest_filter=PackageCrashChild.DISABLED_WritesHalfAPackageAndDies",
              (char*)nullptr);
      ::_exit(127);
    }
    int status = 0;
    ::waitpid(pid, &status, 0);
    ASSERT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << status;
    // The child got as far as writing images into its temporary directory.
    bool saw_temporary = false;
    for (auto& e : fs::directory_iterator(dir_.path()))
      if (e.path().filename().string().find(".vlight-tmp-") != std::string::npos)
        saw_temporary = true;
    EXPECT_TRUE(saw_temporary);
    if (existing) {
      EXPECT_EQ(read_file(pkg_ / "manifest.json"), before);
      EXPECT_TRUE(check_package(pkg_).empty());
    } else {
      EXPECT_FALSE(fs::exists(dest));
    }
  }
}

}  // namespace
}  // namespace vlight::test
