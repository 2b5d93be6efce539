#include "proto/observation.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/support/log_checked_test.h"

namespace morphd::obs {
namespace {

using ObservationTest = testing::LogCheckedTest;

StepState MakeState(float v) {
  StepState s;
  s.gravity = {0.f, v, -1.f};
  s.ang_vel = {v, 2 * v, -v};
  s.joint_vel.fill(v);
  s.joint_pos_rel.fill(-v);
  return s;
}

TEST_F(ObservationTest, GravityIsProjectedIntoTheTrunkFrame) {
  std::array<double, kNumJoints> zero{};
  Measurement m;
  EXPECT_FLOAT_EQ(MeasureStep(m, zero).gravity[2], -1.f);
  // Pitched nose-down by 90 degrees about +y: gravity points along the trunk's +x.
  const double s = std::sqrt(0.5);
  m.quaternion = {s, 0, s, 0};
  auto g = MeasureStep(m, zero).gravity;
  EXPECT_NEAR(g[0], 1.f, 1e-6);
  EXPECT_NEAR(g[2], 0.f, 1e-6);
  // Rolled left-side-up by 90 degrees about +x: gravity along the trunk's -y.
  m.quaternion = {s, s, 0, 0};
  g = MeasureStep(m, zero).gravity;
  EXPECT_NEAR(g[1], -1.f, 1e-6);
}

TEST_F(ObservationTest, JointsAreMeasuredFromTheDefaultPosture) {
  std::array<double, kNumJoints> def{};
  Measurement m;
  for (int j = 0; j < kNumJoints; ++j) {
    def[j] = 0.5 + j;
    m.q[j] = 1.0 + j;
    m.dq[j] = 3.0 * j;
  }
  const StepState st = MeasureStep(m, def);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_FLOAT_EQ(st.joint_pos_rel[j], 0.5f);
    EXPECT_FLOAT_EQ(st.joint_vel[j], 3.f * j);
  }
}

TEST_F(ObservationTest, GyroIsTheTrunkAngularVelocityAsMeasured) {
  std::array<double, kNumJoints> zero{};
  Measurement m;
  m.gyro = {0.25, -1.5, 0.75};
  const StepState st = MeasureStep(m, zero);
  EXPECT_FLOAT_EQ(st.ang_vel[0], 0.25f);
  EXPECT_FLOAT_EQ(st.ang_vel[1], -1.5f);
  EXPECT_FLOAT_EQ(st.ang_vel[2], 0.75f);
}

TEST_F(ObservationTest, LayoutIsThePapersWithTheTrunkRate) {
  EXPECT_EQ(kLayoutVersion, MORPHD_OBS_LAYOUT);
  EXPECT_EQ(kAngVel, 3);
  if constexpr (kLayoutVersion == 2) {
    // Layout 2: gravity 3, trunk angular velocity 3, joint vel 12, joint pos 12, two actions.
    EXPECT_EQ(kJointVel, 6);
    EXPECT_EQ(kStepDim, 3 + 3 + 12 + 12 + 24);
    EXPECT_EQ(kHistoryDim, 4 * 54);
    EXPECT_EQ(kLastAction, 30);
    EXPECT_EQ(kPrevAction, 42);
  } else {
    // Layout 3: layout 2 with the trunk-velocity estimate after the angular velocity.
    EXPECT_EQ(kLinVel, 6);
    EXPECT_EQ(kJointVel, 9);
    EXPECT_EQ(kStepDim, 3 + 3 + 3 + 12 + 12 + 24);
    EXPECT_EQ(kHistoryDim, 4 * 57);
    EXPECT_EQ(kLastAction, 33);
    EXPECT_EQ(kPrevAction, 45);
  }
}

// The velocity estimate is measured in every layout (the simulator and the daemons fill it) and
// reaches the history from layout 3 on, at kLinVel; layout 2's history is unchanged by it.
TEST_F(ObservationTest, TheVelocityEstimateIsInTheHistoryFromLayout3) {
  std::array<double, kNumJoints> zero{};
  Measurement m;
  m.lin_vel = {0.5, -0.25, 0.125};
  const StepState st = MeasureStep(m, zero);
  EXPECT_EQ(st.lin_vel, (std::array<float, 3>{0.5f, -0.25f, 0.125f}));
  HistoryBuilder with, without;
  with.Reset(st);
  without.Reset(MeasureStep(Measurement{}, zero));
  std::array<float, kHistoryDim> a{}, b{};
  with.Write(a);
  without.Write(b);
  if constexpr (kHasLinVel) {
    for (int t = 0; t < kHistoryLength; ++t)
      for (int i = 0; i < 3; ++i) EXPECT_EQ(a[t * kStepDim + kLinVel + i], st.lin_vel[i]) << t << " " << i;
    EXPECT_NE(a, b);
  } else {
    EXPECT_EQ(a, b);
  }
}

TEST_F(ObservationTest, HistoryRollsOldestFirstWithLastTwoActions) {
  HistoryBuilder h;
  h.Reset(MakeState(0.f));
  Action a1{}, a2{};
  a1.fill(1.f);
  a2.fill(2.f);
  h.Push(MakeState(1.f));
  h.RecordAction(a1);
  h.Push(MakeState(2.f));
  h.RecordAction(a2);
  h.Push(MakeState(3.f));
  std::array<float, kHistoryDim> out{};
  h.Write(out);
  // Newest step is s_3, carrying a_{t-1} = a2 and a_{t-2} = a1.
  const float* newest = out.data() + 3 * kStepDim;
  EXPECT_EQ(newest[kGravity + 1], 3.f);
  EXPECT_EQ(newest[kAngVel], 3.f);
  EXPECT_EQ(newest[kAngVel + 1], 6.f);
  EXPECT_EQ(newest[kAngVel + 2], -3.f);
  EXPECT_EQ(newest[kJointVel], 3.f);
  EXPECT_EQ(newest[kJointPos + 11], -3.f);
  EXPECT_EQ(newest[kLastAction], 2.f);
  EXPECT_EQ(newest[kPrevAction], 1.f);
  // The step before carries a1 and zero; the oldest is s_0 from the reset.
  const float* prev = out.data() + 2 * kStepDim;
  EXPECT_EQ(prev[kJointVel], 2.f);
  EXPECT_EQ(prev[kLastAction], 1.f);
  EXPECT_EQ(prev[kPrevAction], 0.f);
  EXPECT_EQ(out[kJointVel], 0.f);
  EXPECT_EQ(out[kGravity + 2], -1.f);
}

TEST_F(ObservationTest, FirstPushFillsEverySlot) {
  HistoryBuilder h;
  h.Push(MakeState(5.f));
  std::array<float, kHistoryDim> out{};
  h.Write(out);
  for (int i = 0; i < kHistoryLength; ++i) EXPECT_EQ(out[i * kStepDim + kJointVel], 5.f);
}

}  // namespace
}  // namespace morphd::obs
