#include "proto/robot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "proto/textproto.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/robots.h"

namespace morphd {
namespace {

using ::testing::HasSubstr;
using RobotTest = testing::LogCheckedTest;

proto::RobotDescription Go1Like() { return testing::Go1Description(); }

TEST_F(RobotTest, ValidDescriptionPasses) { EXPECT_EQ(ValidateRobotDescription(Go1Like()), ""); }

TEST_F(RobotTest, DefaultsMirrorRightLegsAndRearHips) {
  const JointArray q = DefaultJointAngles(Go1Like());
  EXPECT_DOUBLE_EQ(q[JointIndex(Leg::kFL, JointKind::kAbduction)], 0.1);
  EXPECT_DOUBLE_EQ(q[JointIndex(Leg::kFR, JointKind::kAbduction)], -0.1);
  EXPECT_DOUBLE_EQ(q[JointIndex(Leg::kRR, JointKind::kAbduction)], -0.1);
  EXPECT_DOUBLE_EQ(q[JointIndex(Leg::kFL, JointKind::kHip)], 0.8);
  EXPECT_DOUBLE_EQ(q[JointIndex(Leg::kRL, JointKind::kHip)], 1.0);
  EXPECT_DOUBLE_EQ(q[JointIndex(Leg::kRR, JointKind::kKnee)], -1.5);
  const JointArray lo = JointLower(Go1Like()), hi = JointUpper(Go1Like());
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_LT(lo[j], hi[j]);
    EXPECT_GE(q[j], lo[j]);
    EXPECT_LE(q[j], hi[j]);
  }
}

TEST_F(RobotTest, ProfileVectorIsTableIOrder) {
  const auto v = ProfileVector(Go1Like().profile());
  EXPECT_FLOAT_EQ(v[0], 0.40f);
  EXPECT_FLOAT_EQ(v[4], 0.24f);
  EXPECT_FLOAT_EQ(v[5], 4.8f);
  EXPECT_FLOAT_EQ(v[8], 0.16f);
}

TEST_F(RobotTest, ImplausibleValuesAreNamed) {
  auto d = Go1Like();
  d.mutable_profile()->set_base_mass(-1);
  EXPECT_THAT(ValidateRobotDescription(d), HasSubstr("profile.base_mass must be in"));
  d = Go1Like();
  d.mutable_profile()->clear_shank_length();
  EXPECT_THAT(ValidateRobotDescription(d), HasSubstr("profile.shank_length is missing"));
  d = Go1Like();
  d.mutable_knee()->set_default_angle(0.5);
  EXPECT_THAT(ValidateRobotDescription(d), HasSubstr("knee.default_angle"));
  d = Go1Like();
  d.mutable_profile()->set_thigh_length(std::nan(""));
  EXPECT_THAT(ValidateRobotDescription(d), HasSubstr("thigh_length"));
}

}  // namespace
}  // namespace morphd
