// The flow method (issue 13) and its package data: a shadow that moves with the light is moved,
// not cross-faded; the method is exact at captured lights; flow fields kept in a package are
// checked like every image, replace the old ones whole, and a failed preparation leaves the
// package as it was.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <sstream>
#include <thread>

#include "lightfield_fixtures.h"
#include "vlight/lightfield/light_flow.h"
#include "vlight/lightfield/relighter.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;
namespace fs = std::filesystem;

constexpr int kW = 96, kH = 72;
constexpr double kMotion = 150, kRadius = 9;

std::string read_file(const fs::path& f) {
  std::ifstream in(f, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// Grey ground with the black shadow of a disk of radius kRadius px, its centre moving kMotion px
// a metre of light position (15 px between the 3 x 3 lights 0.1 m apart: the shadows of
// neighbouring lights barely overlap, and their insides have nothing to match).
Image shadow_image(const glm::dvec3& light) {
  Image img(kW, kH, 3);
  const double cx = 48 + kMotion * light.x, cy = 36 + kMotion * light.y;
  for (int y = 0; y < kH; ++y)
    for (int x = 0; x < kW; ++x) {
      const bool shadow = std::hypot(x + 0.5 - cx, y + 0.5 - cy) < kRadius;
      for (int c = 0; c < 3; ++c) img.at(x, y, c) = shadow ? 0.02f : 0.6f + 0.1f * float(c);
    }
  return img;
}

class FlowTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto pos = grid_positions(3, 0.1);
    auto w = PackageWriter::begin(pkg(), test_manifest(pos, kW, kH));
    ASSERT_TRUE(w.ok());
    for (size_t i = 0; i < pos.size(); ++i)
      ASSERT_TRUE(w->add_image(int(i), shadow_image(pos[i])).ok());
    ASSERT_TRUE(w->commit().ok());
  }
  fs::path pkg() const { return dir_ / "s.vlight"; }
  static VirtualLight light_at(const glm::dvec3& p) {
    VirtualLight l;
    l.position = p;
    l.direction = {0, 0, 1};
    return l;
  }
  Image render(const std::string& method, const glm::dvec3& at) {
    auto p = Package::open(pkg());
    EXPECT_TRUE(p.ok());
    RelightOptions o;
    o.method = *parse_method(method);
    o.ambient_t = 0;
    auto r = Relighter::create(*p, o);
    EXPECT_TRUE(r.ok()) << (r.ok() ? "" : r.message());
    Image out;
    if (r) {
      EXPECT_TRUE(r->render(light_at(at), &out).ok());
    }
    return out;
  }
  TempDir dir_;
};

double psnr(const Image& a, const Image& b) {
  double se = 0;
  for (size_t i = 0; i < a.pixels.size(); ++i) se += std::pow(a.pixels[i] - b.pixels[i], 2);
  return 10 * std::log10(a.pixels.size() / std::max(se, 1e-20));
}

TEST_F(FlowTest, TheShadowMovesInsteadOfCrossFading) {
  for (glm::dvec3 q :
       {glm::dvec3(0.05, 0.0, 0), glm::dvec3(0.03, 0.06, 0), glm::dvec3(-0.04, -0.02, 0)}) {
    const Image truth = shadow_image(q), flow = render("flow", q), blend = render("delaunay", q);
    for (float v : flow.pixels) ASSERT_TRUE(std::isfinite(v));
    const double pf = psnr(flow, truth), pd = psnr(blend, truth);
    std::printf("shadow at (%.2f, %.2f): flow %.2f dB, delaunay %.2f dB (linear)\n", q.x, q.y, pf,
                pd);
    EXPECT_GT(pf, pd + 3.5);  // measured +10.3, +6.1 and +4.9 dB
  }
}

TEST_F(FlowTest, ExactAtACapturedLight) {
  auto p = Package::open(pkg());
  ASSERT_TRUE(p.ok());
  for (int i : {0, 4, 7}) {
    const Image flow = render("flow", p->manifest().lights[size_t(i)].position);
    EXPECT_EQ(flow.pixels, to_float(**p->image(i)).pixels) << i;
  }
}

TEST_F(FlowTest, StoredFieldsAreCheckedAndUsed) {
  const Image computed = render("flow", {0.05, 0.03, 0});
  auto r = prepare_package_flow(pkg(), 6);
  ASSERT_TRUE(r.ok()) << r.message();
  EXPECT_GT(r->fields, 12u);  // 16 triangulation edges of a 3 x 3 grid, and more neighbours
  EXPECT_TRUE(check_package(pkg()).empty());
  auto p = Package::open(pkg());
  ASSERT_TRUE(p.ok());
  ASSERT_TRUE(p->manifest().flow);
  EXPECT_EQ(p->manifest().flow->edges.size(), r->fields);
  // The stored fields are the ones estimated at start-up without them (half floats both).
  EXPECT_EQ(render("flow", {0.05, 0.03, 0}).pixels, computed.pixels);
  // Preparing again replaces the folder whole.
  const fs::path first = pkg() / fs::path(p->manifest().flow->edges[0].entry.file).parent_path();
  ASSERT_TRUE(fs::is_directory(first));
  std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_TRUE(prepare_package_flow(pkg(), 0).ok());
  EXPECT_FALSE(fs::exists(first));
  EXPECT_TRUE(check_package(pkg()).empty());
  // A damaged field: check names it, and the method refuses it.
  auto again = Package::open(pkg());
  ASSERT_TRUE(again.ok());
  const fs::path f = pkg() / again->manifest().flow->edges[2].entry.file;
  {
    std::fstream io(f, std::ios::in | std::ios::out | std::ios::binary);
    io.seekp(-40, std::ios::end);
    io.write("damaged!", 8);
  }
  auto problems = check_package(pkg());
  ASSERT_FALSE(problems.empty());
  EXPECT_EQ(problems[0].field, "flow.edges[2].sha256") << problems[0].to_string();
  auto damaged = Package::open(pkg());
  ASSERT_TRUE(damaged.ok());
  RelightOptions o;
  o.method = *parse_method("flow");
  auto rl = Relighter::create(*damaged, o);
  ASSERT_FALSE(rl.ok());
  EXPECT_NE(rl.message().find("flow.edges[2]"), std::string::npos) << rl.message();
}

TEST_F(FlowTest, AFailedPreparationLeavesThePackageAsItWas) {
  const std::string before = read_file(pkg() / "manifest.json");
  Status s = save_flow_fields(pkg(), 1, {{0, 1}, {1, 2}, {2, 3}}, [](size_t e) -> Expected<Image> {
    if (e == 1) return Error{"field 1: failed on purpose"};
    return Image(kW, kH, 3);
  });
  ASSERT_FALSE(s.ok());
  EXPECT_NE(s.message().find("on purpose"), std::string::npos);
  EXPECT_EQ(read_file(pkg() / "manifest.json"), before);
  for (const auto& e : fs::directory_iterator(pkg()))
    EXPECT_EQ(e.path().filename().string().rfind("flow-", 0), std::string::npos) << e.path();
  EXPECT_TRUE(check_package(pkg()).empty());
  // Refused before any work: lights that are not the package's, a pair twice.
  EXPECT_FALSE(save_flow_fields(pkg(), 1, {{0, 9}}, [](size_t) -> Expected<Image> {
                 return Image(kW, kH, 3);
               }).ok());
  EXPECT_FALSE(save_flow_fields(pkg(), 1, {{0, 1}, {1, 0}}, [](size_t) -> Expected<Image> {
                 return Image(kW, kH, 3);
               }).ok());
}

// Fields smaller than DIS can take (8 x 6 images) move nothing: the method is delaunay there,
// and preparing such a package works.
TEST_F(FlowTest, TinyImagesAreDelaunay) {
  const auto pos = grid_positions(3, 0.1);
  const fs::path tiny = dir_ / "tiny.vlight";
  auto w = PackageWriter::begin(tiny, test_manifest(pos, 8, 6));
  ASSERT_TRUE(w.ok());
  for (size_t i = 0; i < pos.size(); ++i)
    ASSERT_TRUE(w->add_image(int(i), test_image(8, 6, int(i))).ok());
  ASSERT_TRUE(w->commit().ok());
  ASSERT_TRUE(prepare_package_flow(tiny, 6).ok());
  EXPECT_TRUE(check_package(tiny).empty());
  auto p = Package::open(tiny);
  ASSERT_TRUE(p.ok());
  Image frames[2];
  for (int m = 0; m < 2; ++m) {
    RelightOptions o;
    o.method = *parse_method(m ? "flow" : "delaunay");
    auto r = Relighter::create(*p, o);
    ASSERT_TRUE(r.ok()) << r.message();
    ASSERT_TRUE(r->render(light_at({0.03, 0.04, 0}), &frames[m]).ok());
  }
  // (flow does not fuse Eq. 1 into its pass: equal to float rounding, not bit for bit)
  ASSERT_EQ(frames[0].pixels.size(), frames[1].pixels.size());
  for (size_t i = 0; i < frames[0].pixels.size(); ++i)
    EXPECT_NEAR(frames[0].pixels[i], frames[1].pixels[i], 1e-6f) << i;
}

// A manifest whose flow entries name files that are not in a flow folder (a light's image):
// preparing again replaces the entries and leaves those files alone.
TEST_F(FlowTest, ReplacingFieldsRemovesOnlyAFlowFolder) {
  ASSERT_TRUE(prepare_package_flow(pkg(), 0).ok());
  std::string text = read_file(pkg() / "manifest.json");
  auto m = Package::open(pkg());
  ASSERT_TRUE(m.ok());
  const LightSample& l0 = m->manifest().lights[0];
  Manifest changed = m->manifest();
  for (FlowEdge& e : changed.flow->edges) e.entry = {l0.file, l0.bytes, l0.sha256};
  {
    std::ofstream out(pkg() / "manifest.json");
    out << manifest_to_json(changed);
  }
  ASSERT_TRUE(prepare_package_flow(pkg(), 0).ok());
  EXPECT_TRUE(fs::exists(pkg() / l0.file));
  EXPECT_TRUE(check_package(pkg()).empty());
}

TEST_F(FlowTest, ABadFlowManifestIsRefusedNamingTheField) {
  ASSERT_TRUE(prepare_package_flow(pkg(), 0).ok());
  const std::string text = read_file(pkg() / "manifest.json");
  auto with = [&](const std::string& from, const std::string& to) {
    std::string t = text;
    const size_t at = t.find(from);
    EXPECT_NE(at, std::string::npos) << from;
    if (at != std::string::npos) t.replace(at, from.size(), to);
    Manifest m;
    return parse_manifest(t, "manifest.json", &m);
  };
  auto first = [](const std::vector<Problem>& p) { return p.empty() ? std::string() : p[0].field; };
  EXPECT_EQ(first(with("\"a\": 0", "\"a\": 42")), "flow.edges[0].a");
  EXPECT_EQ(first(with("\"a\": 0", "\"a\": 1")).substr(0, 11), "flow.edges[");
  EXPECT_EQ(first(with("\"scale\": 1", "\"scale\": 0")), "flow.scale");
  EXPECT_EQ(first(with("\"width\": 96", "\"width\": 95")), "flow.width");
}

}  // namespace
}  // namespace vlight::test
