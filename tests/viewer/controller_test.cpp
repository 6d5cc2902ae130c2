// The viewer's input logic without a window: mouse, scroll, right-drag and keys to poses.
#include "vlight/viewer/controller.h"

#include <gtest/gtest.h>

#include <cmath>

namespace vlight::test {
namespace {
using namespace vlight::viewer;

lightfield::LightDomain planar() {
  lightfield::LightDomain d;
  d.object_center = {0, 0, 1.8};
  return d;
}

TEST(Controller, MouseMapsTheViewportOntoTheLightPlane) {
  FlashlightController c(planar(), {0.4, 0.3}, {"nearest", "knn:4", "delaunay"});
  c.set_viewport(800, 600);
  c.mouse_move(400, 300);  // centre
  EXPECT_NEAR(c.state().light.position.x, 0.0, 1e-12);
  EXPECT_NEAR(c.state().light.position.y, 0.0, 1e-12);
  EXPECT_NEAR(c.state().light.position.z, 0.0, 1e-12);
  c.mouse_move(800, 0);  // top right: +x, -y (the rig's y runs down like the image's)
  EXPECT_NEAR(c.state().light.position.x, 0.4, 1e-12);
  EXPECT_NEAR(c.state().light.position.y, -0.3, 1e-12);
  c.mouse_move(5000, -100);  // outside: clamped to the edge
  EXPECT_NEAR(c.state().light.position.x, 0.4, 1e-12);
  // The direction aims at the object.
  const glm::dvec3 aim = glm::normalize(glm::dvec3(0, 0, 1.8) - c.state().light.position);
  EXPECT_NEAR(glm::dot(c.state().light.direction, aim), 1.0, 1e-12);
  c.mouse_move(NAN, 3);  // ignored
  EXPECT_NEAR(c.state().light.position.x, 0.4, 1e-12);
}

TEST(Controller, ScrollSetsTheDistanceAndRightDragTurnsTheBeam) {
  FlashlightController c(planar(), {0.4, 0.3}, {"knn:4"});
  c.set_viewport(100, 100);
  c.scroll(10);
  EXPECT_NEAR(c.state().light.position.z, 0.2, 1e-12);
  c.scroll(1000);
  EXPECT_NEAR(c.state().light.position.z, 0.9 * 1.8, 1e-12);  // never reaches the object
  c.scroll(-1e9);
  EXPECT_NEAR(c.state().light.position.z, 0.0, 1e-12);
  c.right_drag(50, 0);  // 10 degrees of yaw
  EXPECT_NEAR(std::acos(glm::dot(c.state().light.direction, glm::dvec3(0, 0, 1))) * 180 / M_PI,
              10.0, 1e-9);
  c.right_drag(1e6, 1e6);  // clamped at 80 degrees each way
  EXPECT_GT(c.state().light.direction.z, 0.0);
  c.key(Key::kReset);
  EXPECT_NEAR(c.state().light.direction.z, 1.0, 1e-12);
  EXPECT_EQ(c.state().light.position, glm::dvec3(0.0));
}

TEST(Controller, KeysSwitchMethodConeAmbientAndLayers) {
  FlashlightController c(planar(), {0.4, 0.3}, {"nearest", "knn:4", "delaunay"});
  EXPECT_EQ(c.method(), "nearest");
  c.key(Key::kNextMethod);
  EXPECT_EQ(c.method(), "knn:4");
  c.key(Key::kPreviousMethod);
  c.key(Key::kPreviousMethod);
  EXPECT_EQ(c.method(), "delaunay");  // wraps
  ASSERT_TRUE(c.state().light.cone_half_angle_deg);
  EXPECT_EQ(*c.state().light.cone_half_angle_deg, FlashlightController::kDefaultConeDeg);
  c.key(Key::kConeWider);
  EXPECT_EQ(*c.state().light.cone_half_angle_deg, 22.0);
  for (int i = 0; i < 100; ++i) c.key(Key::kConeNarrower);
  EXPECT_EQ(*c.state().light.cone_half_angle_deg, 2.0);
  c.key(Key::kConeToggle);
  EXPECT_FALSE(c.state().light.cone_half_angle_deg);
  EXPECT_EQ(c.state().ambient_t, 0.25);
  for (int i = 0; i < 30; ++i) c.key(Key::kAmbientUp);
  EXPECT_EQ(c.state().ambient_t, 1.0);
  EXPECT_FALSE(c.state().layers);
  c.key(Key::kLayers);
  EXPECT_TRUE(c.state().layers);
  c.key(Key::kReset);
  EXPECT_EQ(c.state().ambient_t, 0.25);
  EXPECT_TRUE(c.state().light.cone_half_angle_deg);
}

TEST(Controller, OutsidePosesReplaceTheMouseAndBadOnesAreIgnored) {
  FlashlightController c(planar(), {0.4, 0.3}, {"knn:4"});
  EXPECT_TRUE(c.set_pose({0.1, 0.2, 0.5}, {0, 0, 2}, 30.0));
  EXPECT_EQ(c.state().light.position, glm::dvec3(0.1, 0.2, 0.5));
  EXPECT_NEAR(c.state().light.direction.z, 1.0, 1e-12);
  EXPECT_EQ(*c.state().light.cone_half_angle_deg, 30.0);
  EXPECT_FALSE(c.set_pose({NAN, 0, 0}, {0, 0, 1}, std::nullopt));
  EXPECT_FALSE(c.set_pose({0, 0, 0}, {0, 0, 0}, std::nullopt));
  EXPECT_FALSE(c.set_pose({0, 0, 0}, {0, 0, 1}, 95.0));
  EXPECT_EQ(c.state().light.position, glm::dvec3(0.1, 0.2, 0.5));  // the last good pose holds
  // Huge and tiny directions normalise without overflow or underflow.
  EXPECT_TRUE(c.set_pose({0.1, 0.2, 0.5}, {0, 1e-300, 1e-300}, 30.0));
  EXPECT_NEAR(c.state().light.direction.y, std::sqrt(0.5), 1e-12);
  EXPECT_TRUE(c.set_pose({0.1, 0.2, 0.5}, {0, 0, 1e300}, 30.0));
  EXPECT_NEAR(c.state().light.direction.z, 1.0, 1e-12);
  // Keys change the settings, not the tracked pose; the mouse takes the light back.
  c.key(Key::kConeWider);
  c.key(Key::kAmbientUp);
  EXPECT_EQ(c.state().light.position, glm::dvec3(0.1, 0.2, 0.5));
  EXPECT_EQ(*c.state().light.cone_half_angle_deg, 32.0);
  c.set_viewport(100, 100);
  c.mouse_move(50, 50);
  EXPECT_EQ(c.state().light.position, glm::dvec3(0.0));
}

TEST(Controller, DirectionalPackagesMapTheViewportToTheHemisphere) {
  lightfield::LightDomain d;
  d.kind = lightfield::DomainKind::kDirectional;
  d.object_center = glm::dvec3(0.0);
  FlashlightController c(d, {1, 1}, {"delaunay"});
  c.set_viewport(200, 200);
  c.mouse_move(100, 100);
  EXPECT_NEAR(c.state().light.position.z, -1.0, 1e-12);  // overhead: towards the camera
  c.mouse_move(200, 100);
  EXPECT_NEAR(glm::length(c.state().light.position), 1.0, 1e-9);
  EXPECT_LT(c.state().light.position.z, 0.0);
}

}  // namespace
}  // namespace vlight::test
