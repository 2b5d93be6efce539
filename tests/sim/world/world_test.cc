#include "sim/world/world.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>

#include "proto/textproto.h"
#include "tests/support/log_checked_test.h"

namespace morphd::sim {
namespace {

using ::testing::HasSubstr;
using WorldTest = testing::LogCheckedTest;

constexpr double kDeg = 3.14159265358979323846 / 180.0;

EpisodeConfig Config(const std::string& robot, double slope) {
  EpisodeConfig c;
  c.robot = LoadRobot(robot);
  c.slope_deg = slope;
  return c;
}

double Tilt(const World& w) {
  return std::acos(std::clamp(
      w.TerrainNormal().dot(w.reading().base_quat.toRotationMatrix().col(2)), -1.0, 1.0));
}

// Each robot stands for 10 s at its default posture, flat and on a 15 degree slope: the trunk
// stays within 20% below and 2% above its placement height and within 0.1 rad of the terrain's
// normal (the settling sag and pitch happen in the first second), does not fall, and after
// settling (t = 2 s) does not creep along the slope by more than 5 mm.
class StandTest : public WorldTest,
                  public ::testing::WithParamInterface<std::tuple<std::string, double>> {};

TEST_P(StandTest, StandsTenSeconds) {
  const auto [robot, slope] = GetParam();
  World w(Config(robot, slope));
  const double h0 = w.reading().base_height;
  const obs::Action zero{};
  Eigen::Vector3d at2 = Eigen::Vector3d::Zero();
  double hmin = 1e9, hmax = -1e9, tilt_max = 0;
  for (int k = 0; k < 500; ++k) {
    const auto& r = w.Step(zero);
    hmin = std::min(hmin, r.base_height);
    hmax = std::max(hmax, r.base_height);
    tilt_max = std::max(tilt_max, Tilt(w));
    ASSERT_FALSE(r.fallen) << r.fall_reason << " at t = " << r.time;
    if (k == 99) at2 = r.base_pos_world;
  }
  EXPECT_NEAR(w.reading().time, 10.0, 1e-9);
  EXPECT_GT(hmin, 0.8 * h0) << robot;
  EXPECT_LT(hmax, 1.02 * h0) << robot;
  EXPECT_LT(tilt_max, 0.1) << robot;
  EXPECT_LT((w.reading().base_pos_world - at2).norm(), 0.005) << robot;
  for (int leg = 0; leg < kNumLegs; ++leg) EXPECT_TRUE(w.reading().foot_contact[leg]);
  // The feet carry the weight: total normal load ~ m g (the trunk is at rest).
  double fz = 0;
  for (const auto& f : w.reading().foot_force_world) fz += f.z();
  const auto& p = w.robot().profile();
  const double m = p.base_mass() + 4 * (p.abduction_mass() + p.thigh_mass() + p.shank_mass() +
                                        w.robot().foot_mass());
  EXPECT_NEAR(fz, m * 9.81, 0.02 * m * 9.81);
}

INSTANTIATE_TEST_SUITE_P(Robots, StandTest,
                         ::testing::Combine(::testing::Values("go1", "stoch4", "stoch5"),
                                            ::testing::Values(0.0, 15.0)));

TEST_F(WorldTest, SensingFramesAndUnits) {
  World w(Config("go1", 15));
  const auto& r = w.Step(obs::Action{});
  // Trunk parallel to the slope: nose up by 15 degrees, gravity toward the tail.
  EXPECT_NEAR(r.rpy.y(), -15 * kDeg, 0.05);
  EXPECT_NEAR(r.step.gravity[0], -std::sin(15 * kDeg), 0.05);
  EXPECT_NEAR(r.step.gravity[2], -std::cos(15 * kDeg), 0.05);
  EXPECT_NEAR(r.step.gravity[1], 0.0, 1e-6);
  for (int j = 0; j < kNumJoints; ++j)
    EXPECT_NEAR(r.step.joint_pos_rel[j], r.q[j] - w.default_joint_angles()[j], 1e-6);
  EXPECT_NEAR(r.base_height, w.TerrainNormal().dot(r.base_pos_world), 1e-12);
  EXPECT_NEAR(r.time, 0.02, 1e-12);
  // Left feet at +y, front feet ahead.
  EXPECT_GT(r.foot_pos_world[0].y(), 0);
  EXPECT_LT(r.foot_pos_world[1].y(), 0);
  EXPECT_GT(r.foot_pos_world[0].x(), r.foot_pos_world[2].x());
  // The history step is built from the reading with proto/observation.h.
  obs::HistoryBuilder h;
  h.Reset(r.step);
  std::array<float, obs::kHistoryDim> hist{};
  h.Write(hist);
  EXPECT_FLOAT_EQ(hist[obs::kGravity + 2], r.step.gravity[2]);
}

// A robot dropped from 0.3 m comes to rest without gaining energy: the total energy (kinetic +
// gravity + stored springs) never rises above its start by more than 0.5%.
TEST_F(WorldTest, DroppedRobotComesToRestWithoutEnergyGain) {
  for (const std::string robot : {"go1", "stoch5"}) {
    auto c = Config(robot, 0);
    c.options.drop_height = 0.3;
    World w(c);
    const double e0 = w.TotalEnergy();
    double emax = e0;
    for (int k = 0; k < 150; ++k) {
      w.Step(obs::Action{});
      emax = std::max(emax, w.TotalEnergy());
    }
    EXPECT_LE(emax, e0 + 0.005 * std::abs(e0)) << robot;
    EXPECT_LT(w.TotalEnergy(), e0) << robot;
    EXPECT_LT(w.KineticEnergy(), 1e-3 * std::abs(e0)) << robot;  // at rest
    EXPECT_FALSE(w.reading().fallen) << robot << ": " << w.reading().fall_reason;
  }
}

// Targets beyond the joint limits are clamped, and the limit stops hold when legs are driven
// into them hard.
TEST_F(WorldTest, JointLimitsHold) {
  World w(Config("go1", 0));
  const JointArray lo = JointLower(w.robot()), hi = JointUpper(w.robot());
  double worst = 0;
  for (int k = 0; k < 100; ++k) {
    obs::Action a;
    for (int j = 0; j < kNumJoints; ++j) a[j] = (k / 25) % 2 ? 10.f : -10.f;
    const auto& r = w.Step(a);
    for (int j = 0; j < kNumJoints; ++j) worst = std::max({worst, r.q[j] - hi[j], lo[j] - r.q[j]});
  }
  EXPECT_LT(worst, 0.03);
}

// The same seed gives the same trajectory (randomised, with pushes); another seed does not.
TEST_F(WorldTest, SameSeedSameTrajectory) {
  auto c = Config("stoch4", 10);
  c.randomize = true;
  c.seed = 7;
  c.ranges.push_probability = 1.0;
  c.ranges.push_interval_min = 0.3;
  c.ranges.push_interval_max = 0.4;
  World a(c), b(c);
  for (int k = 0; k < 60; ++k) {
    obs::Action act{};
    act[1] = act[4] = 0.2f * std::sin(0.3f * k);
    const auto& ra = a.Step(act);
    const auto& rb = b.Step(act);
    ASSERT_EQ(ra.base_pos_world, rb.base_pos_world) << k;
    ASSERT_EQ(ra.q, rb.q) << k;
  }
  EXPECT_GE(a.pushes().size(), 2u);
  EXPECT_EQ(a.randomization().ground_friction, b.randomization().ground_friction);
  c.seed = 8;
  World d(c);
  EXPECT_NE(d.randomization().ground_friction, a.randomization().ground_friction);
  // Reset replays the episode exactly.
  a.Reset(c);
  d.Reset(c);
  for (int k = 0; k < 10; ++k) ASSERT_EQ(a.Step({}).base_pos_world, d.Step({}).base_pos_world);
}

TEST_F(WorldTest, RandomizationStaysInRanges) {
  const auto robot = LoadRobot("go1");
  RandomizationRanges r;
  for (uint64_t seed = 0; seed < 200; ++seed) {
    const auto d = DrawRandomization(r, robot, seed);
    EXPECT_GE(d.ground_friction, r.ground_friction_min);
    EXPECT_LE(d.ground_friction, r.ground_friction_max);
    EXPECT_GE(d.joint_friction, r.joint_friction_min);
    EXPECT_LE(d.joint_friction, r.joint_friction_max);
    EXPECT_GE(d.restitution, r.restitution_min);
    EXPECT_LE(d.restitution, r.restitution_max);
    EXPECT_LE(std::abs(d.com_offset.z()), r.com_offset_max_z);
  }
}

TEST_F(WorldTest, RestitutionMapsToDissipation) {
  for (double e : {0.2, 0.3, 0.4, 0.6}) {
    const double c = DissipationForRestitution(e, 10.0);
    EXPECT_NEAR(RestitutionOfDissipation(c, 1.0), e, 1e-3) << e;
  }
  // Higher dissipation, lower restitution; c = 0 is elastic.
  EXPECT_NEAR(RestitutionOfDissipation(0.0, 1.0), 1.0, 1e-3);
  EXPECT_GT(RestitutionOfDissipation(1.0, 1.0), RestitutionOfDissipation(2.0, 1.0));
  // Unreachable restitution returns the cap.
  EXPECT_EQ(DissipationForRestitution(0.0, 4.0), 4.0);
}

// Without joint stiffness the robot collapses and the fall is reported with its reason.
TEST_F(WorldTest, CollapseIsDetectedAsFall) {
  World w(Config("go1", 0));
  JointArray zero{};
  w.SetPdGains(zero, zero);
  bool fallen = false;
  for (int k = 0; k < 100 && !fallen; ++k) fallen = w.Step({}).fallen;
  EXPECT_TRUE(fallen);
  EXPECT_THAT(w.reading().fall_reason, ::testing::AnyOf(HasSubstr("contact"), HasSubstr("height")));
  // Reset restores the description's gains and a standing robot.
  w.Reset(w.config());
  for (int k = 0; k < 50; ++k) EXPECT_FALSE(w.Step({}).fallen);
}

TEST_F(WorldTest, BadInputIsRefusedWithItsName) {
  World w(Config("go1", 0));
  obs::Action a{};
  a[3] = std::nanf("");
  EXPECT_THAT([&] { w.Step(a); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("action[3]")));
  auto c = Config("go1", 0);
  c.robot.mutable_profile()->set_base_mass(-1);
  EXPECT_THAT([&] { World bad(c); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("profile.base_mass")));
  c = Config("go1", 0);
  c.options.control_dt = 0.0123;
  EXPECT_THAT([&] { World bad(c); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("control_dt")));
  c = Config("go1", 60);
  EXPECT_THAT([&] { World bad(c); },
              ::testing::ThrowsMessage<std::invalid_argument>(HasSubstr("slope_deg")));
  EXPECT_THROW(LoadRobot("no_such_robot"), ConfigError);
  EXPECT_THROW(LoadRobot("../etc/passwd"), ConfigError);
}

}  // namespace
}  // namespace morphd::sim
