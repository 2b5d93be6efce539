#include "clients/safety.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "proto/textproto.h"
#include "tests/support/log_checked_test.h"
#include "tests/support/robots.h"

namespace morphd::clients {
namespace {

using ::testing::HasSubstr;

proto::RobotDescription Go1Like() { return testing::Go1Description(); }

constexpr double kDt = 0.02;

class SafetyTest : public testing::LogCheckedTest {
 protected:
  void SetUp() override {
    LogCheckedTest::SetUp();
    config_.set_stand_up_s(0.1);
    config_.set_hold_s(0.2);
    config_.set_ramp_s(1.0);
    config_.set_blend_s(0.5);
    config_.set_max_step_rad(0.15);
  }
  // A robot at its default posture, level.
  SafetyInput Level(const SafetyController& s) {
    SafetyInput in;
    in.q = s.default_pose();
    return in;
  }
  // Runs ticks with the given answer (null = none) and returns the last command.
  JointCommand Run(SafetyController& s, int ticks, const obs::Action* a) {
    for (int i = 0; i < ticks; ++i) {
      s.Step(now_, Level(s), a);
      now_ += kDt;
    }
    return s.command();
  }
  // Brings a controller through stand-up into kActive with a zero action.
  void ToActive(SafetyController& s) {
    obs::Action zero{};
    Run(s, 40, &zero);
    ASSERT_EQ(s.state(), SafetyState::kActive);
  }
  proto::SafetyConfig config_;
  double now_ = 100.0;  // fake monotonic clock, s
};

TEST_F(SafetyTest, StandsUpFromACrouchWithinTheRateLimit) {
  SafetyController s(config_, Go1Like());
  SafetyInput in;
  in.q = s.safe_pose();
  JointArray prev = in.q;
  for (int i = 0; i < 12; ++i) {
    const auto& c = s.Step(now_, in, nullptr);
    for (int j = 0; j < kNumJoints; ++j) EXPECT_LE(std::abs(c.q[j] - prev[j]), 0.15 + 1e-12);
    prev = c.q;
    in.q = c.q;
    now_ += kDt;
  }
  for (int j = 0; j < kNumJoints; ++j) EXPECT_NEAR(s.command().q[j], s.default_pose()[j], 1e-9);
  EXPECT_EQ(s.state(), SafetyState::kHold);  // standing, no server yet
}

TEST_F(SafetyTest, ClampsToJointLimitsAndRateLimits) {
  SafetyController s(config_, Go1Like());
  ToActive(s);
  obs::Action a{};
  a[JointIndex(Leg::kFL, JointKind::kKnee)] = 1.2f;  // -1.5 + 1.2 = -0.3 > upper -0.916
  a[JointIndex(Leg::kFR, JointKind::kHip)] = -0.1f;
  const auto c1 = Run(s, 1, &a);
  const int knee = JointIndex(Leg::kFL, JointKind::kKnee);
  EXPECT_NEAR(c1.q[knee], -1.5 + 0.15, 1e-9);  // one rate-limited step
  EXPECT_NEAR(c1.q[JointIndex(Leg::kFR, JointKind::kHip)], 0.7, 1e-6);
  const auto c2 = Run(s, 10, &a);
  EXPECT_NEAR(c2.q[knee], -0.916, 1e-9);  // clamped at the upper limit
  EXPECT_GT(s.counters().clamped_joints, 0u);
  EXPECT_GT(s.counters().rate_limited_joints, 0u);
  EXPECT_NEAR(s.applied_action()[knee], -0.916 + 1.5, 1e-6);
}

TEST_F(SafetyTest, DefaultRateLimitIsEachJointsSpeedLimitPerTick) {
  config_.clear_max_step_rad();  // 0: from the description (hip 30.1, knee 20.06 rad/s)
  SafetyController s(config_, Go1Like());
  ToActive(s);
  obs::Action a{};
  const int hip = JointIndex(Leg::kFL, JointKind::kHip);
  const int knee = JointIndex(Leg::kFL, JointKind::kKnee);
  a[hip] = 1.0f;
  a[knee] = -1.0f;
  const auto c = Run(s, 1, &a);
  EXPECT_NEAR(c.q[hip], 0.8 + 30.1 * 0.02, 1e-9);
  EXPECT_NEAR(c.q[knee], -1.5 - 20.06 * 0.02, 1e-9);
  // A trot-sized step (0.28 rad) passes unchanged.
  a[hip] = 0.602f + 0.28f;
  a[knee] = -0.4012f + 0.28f;
  const auto d = Run(s, 1, &a);
  EXPECT_NEAR(d.q[hip], 0.8 + 0.882, 1e-6);
  EXPECT_NEAR(d.q[knee], -1.5 - 0.1212, 1e-6);
  config_.set_max_step_rad(-0.1);
  EXPECT_THROW(SafetyController(config_, Go1Like()), ConfigError);
}

TEST_F(SafetyTest, NaNAndOutOfRangeActionsNeverReachAMotor) {
  ExpectLog(spdlog::level::warn, "rejected action");
  SafetyController s(config_, Go1Like());
  ToActive(s);
  const JointCommand before = s.command();
  obs::Action bad{};
  bad[4] = std::nanf("");
  const auto c = Run(s, 1, &bad);
  obs::Action huge{};
  huge[0] = 9.f;
  const auto c2 = Run(s, 1, &huge);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_TRUE(std::isfinite(c.q[j]));
    EXPECT_DOUBLE_EQ(c.q[j], before.q[j]);   // held
    EXPECT_DOUBLE_EQ(c2.q[j], before.q[j]);
  }
  EXPECT_EQ(s.counters().rejected_actions, 2u);
  EXPECT_EQ(s.state(), SafetyState::kHold);
}

TEST_F(SafetyTest, WatchdogHoldsRampsToCrouchAndBlendsBack) {
  ExpectLog(spdlog::level::warn, "ramping to crouch");
  ExpectLog(spdlog::level::warn, "safe pose reached");
  SafetyController s(config_, Go1Like());
  ToActive(s);
  obs::Action a{};
  a[1] = 0.1f;  // a small offset the policy keeps asking for
  Run(s, 5, &a);
  const JointCommand active = s.command();
  // The server stops: hold for hold_s (0.2 s = 10 ticks), targets unchanged.
  for (int i = 0; i < 10; ++i) {
    const auto c = Run(s, 1, nullptr);
    EXPECT_EQ(s.state(), SafetyState::kHold) << i;
    EXPECT_EQ(c.q, active.q);
  }
  // Then the ramp: first back to the standing posture over settle_s (0.05 s: at 0.02 s 40 % of
  // the way, at 0.04 s 80 %; the held hip offset goes away), then to the crouch over ramp_s
  // (1 s = 50 ticks), which at 0.06 s has gone 1 % of the way (hip 0.35, knee 0.7 rad).
  Run(s, 1, nullptr);
  EXPECT_EQ(s.state(), SafetyState::kRampToSafe);
  Run(s, 1, nullptr);
  EXPECT_NEAR(s.command().q[1], active.q[1] + 0.4 * (s.default_pose()[1] - active.q[1]), 1e-6);
  Run(s, 2, nullptr);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_NEAR(s.command().q[j], s.default_pose()[j], 0.008);
  Run(s, 25, nullptr);
  const int knee = JointIndex(Leg::kRL, JointKind::kKnee);
  const double mid = s.command().q[knee];
  EXPECT_LT(mid, active.q[knee] - 0.1);
  EXPECT_GT(mid, s.safe_pose()[knee] + 0.1);
  Run(s, 30, nullptr);
  EXPECT_EQ(s.state(), SafetyState::kSafe);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_NEAR(s.command().q[j], s.safe_pose()[j], 1e-9);
  EXPECT_GT(s.command().kp[0], 0);  // crouch keeps the PD on
  // Answers return: blend back over blend_s (25 ticks), no step beyond the rate limit.
  JointArray prev = s.command().q;
  for (int i = 0; i < 26; ++i) {
    const auto c = Run(s, 1, &a);
    for (int j = 0; j < kNumJoints; ++j) EXPECT_LE(std::abs(c.q[j] - prev[j]), 0.15 + 1e-12);
    prev = c.q;
    if (i < 24) {
      EXPECT_EQ(s.state(), SafetyState::kBlendBack) << i;
    }
    // The blend goes to the standing posture (hip 1 from crouch +0.35 to 0), not to the
    // policy's +0.1: at 23/25 of it the hip is 0.028 from standing (0.12 if it went to the
    // policy's target).
    if (i == 23) EXPECT_NEAR(c.q[1], s.default_pose()[1], 0.04);
  }
  EXPECT_EQ(s.state(), SafetyState::kActive);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_NEAR(s.command().q[j], active.q[j], 1e-9);
  const auto& n = s.counters();
  EXPECT_EQ(n.entered[static_cast<int>(SafetyState::kHold)], 1u);
  EXPECT_EQ(n.entered[static_cast<int>(SafetyState::kRampToSafe)], 1u);
  EXPECT_EQ(n.entered[static_cast<int>(SafetyState::kSafe)], 1u);
  EXPECT_EQ(n.entered[static_cast<int>(SafetyState::kBlendBack)], 1u);  // after safe only
}

TEST_F(SafetyTest, StandUpHandsOverToThePolicyWithoutABlend) {
  SafetyController s(config_, Go1Like());
  obs::Action a{};
  const int hip = JointIndex(Leg::kFL, JointKind::kHip);
  a[hip] = 0.1f;
  for (int i = 0; i < 40 && s.state() != SafetyState::kActive; ++i) Run(s, 1, &a);
  ASSERT_EQ(s.state(), SafetyState::kActive);
  EXPECT_EQ(s.counters().entered[static_cast<int>(SafetyState::kBlendBack)], 0u);
  // The first active tick applies the policy's own target (within the rate limit).
  EXPECT_NEAR(s.command().q[hip], 0.8 + 0.1, 1e-6);
  EXPECT_NEAR(s.applied_action()[hip], 0.1f, 1e-6);
}

TEST_F(SafetyTest, ShortGapsOnlyHold) {
  SafetyController s(config_, Go1Like());
  ToActive(s);
  obs::Action a{};
  for (int k = 0; k < 5; ++k) {
    Run(s, 3, nullptr);  // 60 ms late: below hold_s
    EXPECT_EQ(s.state(), SafetyState::kHold);
    Run(s, 2, &a);
    EXPECT_EQ(s.state(), SafetyState::kActive);
  }
  EXPECT_EQ(s.counters().entered[static_cast<int>(SafetyState::kRampToSafe)], 0u);
  EXPECT_EQ(s.counters().entered[static_cast<int>(SafetyState::kHold)], 5u);
}

TEST_F(SafetyTest, DampingModeRampsStiffnessToZero) {
  ExpectLog(spdlog::level::warn, "ramping to damping");
  ExpectLog(spdlog::level::warn, "safe pose reached");
  config_.set_safe_mode(proto::SAFE_DAMPING);
  config_.set_damping_kd(3.0);
  SafetyController s(config_, Go1Like());
  ToActive(s);
  Run(s, 11, nullptr);
  ASSERT_EQ(s.state(), SafetyState::kRampToSafe);
  Run(s, 25, nullptr);
  EXPECT_NEAR(s.command().kp[0], 40.0, 4.0);  // about half way
  Run(s, 30, nullptr);
  EXPECT_EQ(s.state(), SafetyState::kSafe);
  EXPECT_EQ(s.command().kp[0], 0.0);
  EXPECT_EQ(s.command().kd[0], 3.0);
  EXPECT_TRUE(s.command().damping);
  obs::Action a{};
  Run(s, 30, &a);
  EXPECT_EQ(s.state(), SafetyState::kActive);
  EXPECT_EQ(s.command().kp[0], 80.0);
}

TEST_F(SafetyTest, ExcessiveTiltStopsAndLatches) {
  ExpectLog(spdlog::level::err, "tilt roll=1.00");
  SafetyController s(config_, Go1Like());
  ToActive(s);
  SafetyInput in = Level(s);
  in.roll = 1.0;
  obs::Action a{};
  s.Step(now_, in, &a);
  EXPECT_EQ(s.state(), SafetyState::kStopped);
  EXPECT_EQ(s.command().kp[5], 0.0);
  EXPECT_TRUE(s.command().damping);
  Run(s, 50, &a);  // level again, answers flowing: stays stopped
  EXPECT_EQ(s.state(), SafetyState::kStopped);
}

TEST_F(SafetyTest, LostStateStops) {
  ExpectLog(spdlog::level::err, "robot state lost");
  SafetyController s(config_, Go1Like());
  ToActive(s);
  SafetyInput in = Level(s);
  in.q[3] = std::nan("");
  s.Step(now_, in, nullptr);
  EXPECT_EQ(s.state(), SafetyState::kStopped);
  for (double q : s.command().q) EXPECT_TRUE(std::isfinite(q));
}

TEST_F(SafetyTest, BadConfigIsNamed) {
  config_.set_ramp_s(0);
  try {
    SafetyController s(config_, Go1Like());
    FAIL() << "no throw";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("ramp_s must be > 0"));
  }
}

}  // namespace
}  // namespace morphd::clients
