// Synthesis into a dataset package, verified by lightfield's checker (integration).
#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "test_support.h"
#include "vlight/capture/synth.h"
#include "vlight/lightfield/package.h"

namespace vlight::capture {
namespace {

CapturePlan tiny_plan() {
  auto plan = make_grid_plan({{2, 2, 0.2}});
  EXPECT_TRUE(plan.ok());
  return *plan;
}

TEST(SynthPackage, WritesAPackageThatChecksClean) {
  test::TempDir dir;
  const Scene scene = sample_scene(48, 36);
  const CapturePlan plan = tiny_plan();
  const auto dest = dir / "tiny.vlight";
  SynthOptions options;
  options.progress = false;
  int calls = 0;
  options.on_image = [&](int i, int n) {
    EXPECT_EQ(i, calls);
    EXPECT_EQ(n, 4);
    ++calls;
  };
  Status st = synth_package(scene, plan, dest, options);
  ASSERT_TRUE(st.ok()) << st.message();
  EXPECT_EQ(calls, 4);
  const auto problems = lightfield::check_package(dest);
  for (const auto& p : problems) ADD_FAILURE() << p.to_string();

  auto pkg = lightfield::Package::open(dest);
  ASSERT_TRUE(pkg.ok()) << pkg.message();
  const auto& m = pkg->manifest();
  ASSERT_EQ(pkg->size(), 4);
  EXPECT_EQ(m.camera.width, 48);
  EXPECT_EQ(m.camera.height, 36);
  EXPECT_EQ(m.capture_device, "vlight capture synth");
  EXPECT_EQ(m.capture_plan, plan.source);
  EXPECT_EQ(m.domain.kind, lightfield::DomainKind::kPlanar);
  EXPECT_EQ(m.domain.object_center, scene.object_center);
  EXPECT_EQ(m.provenance.at("scene"), "embedded sample");
  EXPECT_TRUE(m.ambient.has_value());
  for (int i = 0; i < 4; ++i) EXPECT_EQ(m.lights[size_t(i)].position, plan.positions[size_t(i)]);

  // Image 2 is the renderer's picture of light 2, to half precision.
  auto renderer = SynthRenderer::create(scene);
  ASSERT_TRUE(renderer.ok());
  lightfield::VirtualLight light;
  light.position = plan.positions[2];
  const auto expected = renderer->render(light);
  auto stored = pkg->image(2);
  ASSERT_TRUE(stored.ok()) << stored.message();
  const auto got = lightfield::to_float(**stored);
  ASSERT_EQ(got.size(), expected.size());
  for (size_t k = 0; k < got.size(); ++k) {
    ASSERT_NEAR(got.pixels[k], expected.pixels[k], 1e-3 * expected.pixels[k] + 1e-4) << k;
  }
}

TEST(SynthPackage, DirectionalPlanMakesADirectionalPackageOfDistantLights) {
  test::TempDir dir;
  const Scene scene = dome_scene(40, 40);
  auto plan = preset_plan("dome:20x4,60x3");
  ASSERT_TRUE(plan.ok()) << plan.message();
  const auto dest = dir / "dome.vlight";
  SynthOptions options;
  options.progress = false;
  Status st = synth_package(scene, *plan, dest, options);
  ASSERT_TRUE(st.ok()) << st.message();
  for (const auto& p : lightfield::check_package(dest)) ADD_FAILURE() << p.to_string();

  auto pkg = lightfield::Package::open(dest);
  ASSERT_TRUE(pkg.ok()) << pkg.message();
  const auto& m = pkg->manifest();
  ASSERT_EQ(pkg->size(), 8);
  EXPECT_EQ(m.domain.kind, lightfield::DomainKind::kDirectional);
  EXPECT_EQ(m.domain.object_center, scene.object_center);
  EXPECT_EQ(m.capture_plan, "dome:20x4,60x3");
  EXPECT_EQ(m.provenance.at("scene"), "embedded dome");
  auto renderer = SynthRenderer::create(scene);
  ASSERT_TRUE(renderer.ok());
  for (int i = 0; i < 8; ++i) {
    const glm::dvec3& d = plan->directions[size_t(i)];
    EXPECT_NEAR(glm::length(m.lights[size_t(i)].direction - d), 0.0, 1e-12) << i;
    if (i != 1 && i != 7) continue;  // a low ring light and the zenith
    // Image i is the renderer's distant light from direction i, to half precision.
    const auto expected = renderer->render_distant(d, glm::dvec3(1.0));
    auto stored = pkg->image(i);
    ASSERT_TRUE(stored.ok()) << stored.message();
    const auto got = lightfield::to_float(**stored);
    ASSERT_EQ(got.size(), expected.size());
    for (size_t k = 0; k < got.size(); ++k)
      ASSERT_NEAR(got.pixels[k], expected.pixels[k], 1e-3 * expected.pixels[k] + 1e-4) << k;
  }

  CapturePlan both = *plan;
  both.positions = {{0, 0, 0}};
  st = synth_package(scene, both, dir / "both.vlight", options);
  ASSERT_FALSE(st.ok());
  EXPECT_NE(st.message().find("both positions and directions"), std::string::npos);
  CapturePlan zero;
  zero.directions = {{0, 0, 0}};
  EXPECT_FALSE(synth_package(scene, zero, dir / "zero.vlight", options).ok());
}

TEST(SynthPackage, FailureLeavesNothingAtTheDestination) {
  test::TempDir dir;
  const auto dest = dir / "broken.vlight";
  SynthOptions options;
  options.progress = false;
  options.on_image = [](int i, int) {
    if (i == 1) throw std::runtime_error("stop");
  };
  Status st = synth_package(sample_scene(32, 24), tiny_plan(), dest, options);
  EXPECT_FALSE(st.ok());
  EXPECT_NE(st.message().find("stop"), std::string::npos) << st.message();
  EXPECT_FALSE(std::filesystem::exists(dest));

  CapturePlan empty;
  EXPECT_FALSE(synth_package(sample_scene(32, 24), empty, dest, options).ok());
  CapturePlan nan_plan;
  nan_plan.positions = {{std::nan(""), 0, 0}};
  EXPECT_FALSE(synth_package(sample_scene(32, 24), nan_plan, dest, options).ok());
}

}  // namespace
}  // namespace vlight::capture
