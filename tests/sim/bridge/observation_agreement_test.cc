// The simulator (training data) and the robot daemon (deployment) must give the policy the same
// observation of the same robot state: both call obs::MeasureStep, the simulator on its exact
// state and the daemon on what the robot's state packet carries (float32 on every wire).
#include <gtest/gtest.h>

#include <cmath>

#include "clients/robot_daemon.h"
#include "proto/observation.h"
#include "proto/robot.h"
#include "sim/world/world.h"
#include "tests/support/log_checked_test.h"

namespace morphd::sim {
namespace {

class ObservationAgreementTest : public morphd::testing::LogCheckedTest,
                                 public ::testing::WithParamInterface<const char*> {};

TEST_P(ObservationAgreementTest, SimulatorAndDaemonSeeTheSameStep) {
  EpisodeConfig config;
  config.robot = LoadRobot(GetParam());
  config.slope_deg = 12;  // a tilted trunk: all three gravity components non-zero
  World world(config);
  obs::Action a{};
  for (int tick = 0; tick < 20; ++tick) {
    for (int j = 0; j < kNumJoints; ++j) a[j] = 0.15f * std::sin(0.3f * tick + j);
    world.Step(a);
  }
  const SensorReading& r = world.reading();
  // What the robot's low-level link reports: float32 quaternion and joints.
  clients::RobotState packet;
  packet.quaternion = {static_cast<float>(r.base_quat.w()), static_cast<float>(r.base_quat.x()),
                       static_cast<float>(r.base_quat.y()), static_cast<float>(r.base_quat.z())};
  for (int i = 0; i < 3; ++i) packet.gyro[i] = static_cast<float>(r.base_ang_vel_body[i]);
  for (int j = 0; j < kNumJoints; ++j) {
    packet.q[j] = static_cast<float>(r.q[j]);
    packet.dq[j] = static_cast<float>(r.qd[j]);
  }
  // The foot-force sensors in newtons (what sim/bridge relays; link.foot_force_newtons_per_unit 1).
  for (int leg = 0; leg < kNumLegs; ++leg)
    packet.foot_force[leg] = static_cast<float>(r.foot_force_world[leg].norm());
  kin::TrunkVelocityEstimator velocity(config.robot);
  const obs::StepState daemon = obs::MeasureStep(clients::ToMeasurement(packet, velocity, 1.0),
                                                 DefaultJointAngles(config.robot));
  const obs::StepState& sim = r.step;
  EXPECT_GT(std::abs(sim.gravity[0]), 0.05f);  // the slope really tilts the trunk
  EXPECT_GT(std::abs(sim.ang_vel[0]) + std::abs(sim.ang_vel[1]) + std::abs(sim.ang_vel[2]), 1e-3f)
      << "the swinging legs really turn the trunk";
  // Equal up to the float32 rounding of the wire (a few ulps of values of order 1 .. 10).
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(daemon.gravity[i], sim.gravity[i], 1e-6) << i;
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(daemon.ang_vel[i], sim.ang_vel[i], 1e-6 * (1 + std::abs(sim.ang_vel[i]))) << i;
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_NEAR(daemon.joint_pos_rel[j], sim.joint_pos_rel[j], 1e-6) << j;
    EXPECT_NEAR(daemon.joint_vel[j], sim.joint_vel[j], 1e-5 * (1 + std::abs(sim.joint_vel[j]))) << j;
  }
  // The trunk-velocity estimate (layout 3): the same feet loaded, the same value.
  EXPECT_GT(velocity.feet(), 0) << "the robot stands: its feet carry load";
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(daemon.lin_vel[i], sim.lin_vel[i], 1e-4 * (1 + std::abs(sim.lin_vel[i]))) << i;
  // With the packet's values as the exact state, the two are the same bytes.
  kin::TrunkVelocityEstimator velocity2(config.robot);
  obs::Measurement exact = clients::ToMeasurement(packet, velocity2, 1.0);
  const auto def = DefaultJointAngles(config.robot);
  const obs::StepState again = obs::MeasureStep(exact, def);
  EXPECT_EQ(0, std::memcmp(&again, &daemon, sizeof(again)));
}

INSTANTIATE_TEST_SUITE_P(Robots, ObservationAgreementTest,
                         ::testing::Values("go1", "stoch4", "stoch5"));

}  // namespace
}  // namespace morphd::sim
