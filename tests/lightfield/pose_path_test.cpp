#include "vlight/lightfield/pose_path.h"

#include <gtest/gtest.h>

#include "test_support.h"

namespace vlight::test {
namespace {
using namespace vlight::lightfield;

TEST(PosePath, ParsesRowsHeaderCommentsAndCones) {
  auto p = parse_pose_path(
      "px,py,pz,dx,dy,dz,cone_deg\n# a comment\n\n0,0,1,0,0,1\r\n0.1,0.2,0.3,0,0,1,20\n", "p.csv",
      15.0);
  ASSERT_TRUE(p.ok()) << p.message();
  ASSERT_EQ(p->size(), 2u);
  EXPECT_EQ(*(*p)[0].cone_half_angle_deg, 15.0);
  EXPECT_EQ(*(*p)[1].cone_half_angle_deg, 20.0);
  EXPECT_EQ((*p)[1].position, glm::dvec3(0.1, 0.2, 0.3));
  auto omni = parse_pose_path("0,0,1,0,0,1\n", "p.csv");
  ASSERT_TRUE(omni.ok());
  EXPECT_FALSE((*omni)[0].cone_half_angle_deg.has_value());
}

TEST(PosePath, ErrorsNameFileLineAndField) {
  struct Case {
    const char* text;
    const char* message;
  } cases[] = {
      {"0,0,1,0,0,1\n0,0,x,0,0,1\n", "p.csv:2: pz: not a finite number ('x')"},
      {"0,0,1,0,0\n", "p.csv:1: expected 6 or 7 fields"},
      {"0,0,1,0,0,0\n", "p.csv:1: dx,dy,dz: zero-length direction"},
      {"0,0,1,0,0,1,95\n", "p.csv:1: cone_deg: must be in (0, 90)"},
      {"0,0,1,nan,0,1\n", "p.csv:1: dx: not a finite number"},
      {"0,0,1e999,0,0,1\n", "p.csv:1: pz: not a finite number"},
      {"# nothing\n", "p.csv: no poses"},
  };
  for (const auto& c : cases) {
    auto p = parse_pose_path(c.text, "p.csv");
    ASSERT_FALSE(p.ok()) << c.text;
    EXPECT_NE(p.message().find(c.message), std::string::npos) << p.message();
  }
  EXPECT_FALSE(read_pose_path("/nonexistent/path.csv").ok());
}

TEST(PosePath, WriteReadRoundTrip) {
  TempDir dir;
  std::vector<VirtualLight> poses(3);
  poses[1].position = {0.25, -0.125, 0.5};
  poses[1].cone_half_angle_deg = 17.5;
  ASSERT_TRUE(write_pose_path(dir / "p.csv", poses).ok());
  auto back = read_pose_path(dir / "p.csv");
  ASSERT_TRUE(back.ok()) << back.message();
  ASSERT_EQ(back->size(), 3u);
  EXPECT_EQ((*back)[1].position, poses[1].position);
  EXPECT_EQ(*(*back)[1].cone_half_angle_deg, 17.5);
  EXPECT_FALSE((*back)[0].cone_half_angle_deg.has_value());
}

}  // namespace
}  // namespace vlight::test
