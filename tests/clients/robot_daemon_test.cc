#include "clients/robot_daemon.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <thread>

#include "clients/go1_wire.h"
#include "clients/udp_link.h"
#include "proto/textproto.h"
#include "tests/clients/fake_server.h"
#include "tests/clients/test_robots.h"
#include "tests/support/log_checked_test.h"

namespace morphd::clients {
namespace {

using testing::FakeServer;
using testing::KinematicGo1;
using RobotDaemonTest = morphd::testing::LogCheckedTest;

TEST_F(RobotDaemonTest, TheStatePacketBecomesTheMeasurementOfTheObservationStep) {
  RobotState st;
  st.quaternion = {0.5f, 0.5f, -0.5f, 0.5f};
  for (int j = 0; j < kNumJoints; ++j) {
    st.q[j] = 0.1 * j;
    st.dq[j] = -0.2 * j;
  }
  st.gyro = {0.1f, -0.2f, 0.3f};
  const auto desc = testing::Go1Description();
  kin::TrunkVelocityEstimator velocity(desc);
  const obs::Measurement m = ToMeasurement(st, velocity, 1.0);
  EXPECT_EQ(m.quaternion, (std::array<double, 4>{0.5, 0.5, -0.5, 0.5}));
  EXPECT_EQ(m.q, st.q);
  EXPECT_EQ(m.dq, st.dq);
  EXPECT_EQ(m.gyro, (std::array<double, 3>{0.1f, -0.2f, 0.3f}));
  // No foot force: no foot is loaded, the estimate holds its start (zero).
  EXPECT_EQ(m.lin_vel, (std::array<double, 3>{0, 0, 0}));
  EXPECT_EQ(velocity.feet(), 0);
}

// The foot-force sensors' scale (link.foot_force_newtons_per_unit) decides which feet the
// velocity estimate reads: the same raw readings load no foot at 1 N a unit (each under the
// stance threshold) and all four at 10 (each over the foot threshold).
TEST_F(RobotDaemonTest, TheFootForceScaleDecidesWhichFeetTheVelocityEstimateReads) {
  const auto desc = testing::Go1Description();
  kin::TrunkVelocityEstimator velocity(desc);
  RobotState st;
  for (int j = 0; j < kNumJoints; ++j) {
    st.q[j] = DefaultJointAngles(desc)[j];
    st.dq[j] = 0.5;
  }
  const float raw = static_cast<float>(0.5 * velocity.stance_threshold_n());
  ASSERT_GT(10 * raw, velocity.load_threshold_n());
  st.foot_force = {raw, raw, raw, raw};
  ToMeasurement(st, velocity, 1.0);
  EXPECT_EQ(velocity.feet(), 0);
  const obs::Measurement m = ToMeasurement(st, velocity, 10.0);
  EXPECT_EQ(velocity.feet(), 4);
  EXPECT_GT(std::abs(m.lin_vel[0]) + std::abs(m.lin_vel[2]), 0.01);
}

proto::RobotDaemonConfig DaemonConfig(const KinematicGo1& robot, const FakeServer& server) {
  proto::RobotDaemonConfig c;
  c.set_robot("go1");
  c.mutable_link()->set_robot_port(robot.port());
  c.mutable_link()->set_rate_hz(500);
  // Not the subject here: the default 0.1 s stopped a kinematic robot starved by a loaded
  // 2-core machine running four of these tests at once.
  c.mutable_link()->set_state_timeout_s(0.5);
  auto* e = c.mutable_session()->add_server();
  e->set_tcp_port(server.tcp_port());
  c.mutable_safety()->set_stand_up_s(0.2);
  c.mutable_safety()->set_hold_s(0.2);
  c.mutable_safety()->set_ramp_s(0.5);
  c.mutable_safety()->set_blend_s(0.3);
  c.set_status_every_s(0);
  return c;
}

TEST_F(RobotDaemonTest, ABadFootForceScaleIsRefusedWithTheFieldName) {
  KinematicGo1 robot;
  FakeServer server;
  server.Start();  // gives the session config its port; nothing connects
  for (double bad : {0.0, -1.0, std::nan("")}) {
    auto cfg = DaemonConfig(robot, server);
    cfg.mutable_link()->set_foot_force_newtons_per_unit(bad);
    const auto desc = testing::Go1Description();
    UdpLinkBackend backend(cfg.link(), MakeCodec("go1", cfg.link()));
    ClientSession session(cfg.session(), desc);
    try {
      RobotDaemon daemon(cfg, desc, &backend, &session);
      ADD_FAILURE() << "accepted foot_force_newtons_per_unit " << bad;
    } catch (const ConfigError& e) {
      EXPECT_NE(std::string(e.what()).find("link.foot_force_newtons_per_unit"), std::string::npos)
          << e.what();
    }
  }
}

// The whole daemon over the real Go1 wire and the real session, once per LowState firmware
// variant (detected, as shipped): the server answers, stops (killed), comes back. The robot
// holds, ramps to the crouch, then blends back to the policy.
class RobotDaemonVariantTest : public morphd::testing::LogCheckedTest,
                               public ::testing::WithParamInterface<const char*> {};

TEST_P(RobotDaemonVariantTest, HoldsCrouchesAndResumesWhenTheServerDiesAndReturns) {
  ExpectLog(spdlog::level::warn, "ramping to crouch");
  ExpectLog(spdlog::level::warn, "safe pose reached");
  ExpectLog(spdlog::level::warn, "no session with");
  ExpectLog(spdlog::level::warn, "server closed the connection");
  const auto variant = go1::ParseVariant(GetParam());
  ASSERT_TRUE(variant);
  KinematicGo1 robot(*variant);
  FakeServer server;
  server.set_action_value(0.05f);
  server.Start();
  const auto desc = testing::Go1Description();
  auto cfg = DaemonConfig(robot, server);
  UdpLinkBackend backend(cfg.link(), MakeCodec("go1", cfg.link()));
  ClientSession session(cfg.session(), desc);
  RobotDaemon daemon(cfg, desc, &backend, &session);
  std::thread run([&] { EXPECT_EQ(daemon.Run(), 0); });
  const auto& s = daemon.safety();
  const int knee = JointIndex(Leg::kFL, JointKind::kKnee);
  const double stand_knee = -1.5 + 0.05;
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  EXPECT_EQ(s.state(), SafetyState::kActive);
  EXPECT_NEAR(robot.q(knee), stand_knee, 0.02);
  server.Stop();
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  EXPECT_EQ(s.state(), SafetyState::kSafe);
  EXPECT_NEAR(robot.q(knee), s.safe_pose()[knee], 0.02);  // crouched
  server.Start();
  std::this_thread::sleep_for(std::chrono::milliseconds(2000));
  EXPECT_EQ(s.state(), SafetyState::kActive);
  EXPECT_NEAR(robot.q(knee), stand_knee, 0.02);
  daemon.RequestStop();
  run.join();
  const auto& n = s.counters();
  EXPECT_EQ(n.entered[static_cast<int>(SafetyState::kStopped)], 0u);
  EXPECT_GE(n.entered[static_cast<int>(SafetyState::kRampToSafe)], 1u);
  EXPECT_GE(n.entered[static_cast<int>(SafetyState::kBlendBack)], 1u);  // back from the crouch
  EXPECT_GT(backend.counters().received, 1000u);  // ~500 Hz inner loop over ~4 s
  EXPECT_EQ(backend.counters().bad_packets, 0u);
  EXPECT_GT(robot.commands(), 1000u);
  EXPECT_THAT(backend.state_variant(), ::testing::HasSubstr(std::string(GetParam()) + " detected"));
}

INSTANTIATE_TEST_SUITE_P(Go1Variants, RobotDaemonVariantTest,
                         ::testing::Values("807-xor", "807-plain", "820-xor", "820-plain"));

TEST_F(RobotDaemonTest, ExcessiveTiltStopsTheRobot) {
  ExpectLog(spdlog::level::err, "tilt roll=1.20");
  KinematicGo1 robot;
  FakeServer server;
  server.Start();
  const auto desc = testing::Go1Description();
  auto cfg = DaemonConfig(robot, server);
  UdpLinkBackend backend(cfg.link(), MakeGo1Codec(true));
  ClientSession session(cfg.session(), desc);
  RobotDaemon daemon(cfg, desc, &backend, &session);
  std::thread run([&] { daemon.Run(); });
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  robot.set_roll(1.2f);
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  EXPECT_EQ(daemon.safety().state(), SafetyState::kStopped);
  daemon.RequestStop();
  run.join();
  EXPECT_EQ(daemon.safety().command().kp[0], 0.0);  // latched damping
  EXPECT_TRUE(daemon.safety().command().damping);
}

TEST_F(RobotDaemonTest, NoRobotIsReportedNotHung) {
  ExpectLog(spdlog::level::err, "no state from the go1 robot");
  FakeServer server;
  server.Start();
  proto::RobotDaemonConfig cfg;
  cfg.mutable_link()->set_robot_port(9);  // discard: nothing answers
  cfg.mutable_session()->add_server()->set_tcp_port(server.tcp_port());
  const auto desc = testing::Go1Description();
  UdpLinkBackend backend(cfg.link(), MakeGo1Codec(true));
  ClientSession session(cfg.session(), desc);
  RobotDaemon daemon(cfg, desc, &backend, &session);
  EXPECT_EQ(daemon.Run(0.3), 1);
}


// A Go1 whose LowState validates under no known variant (here: 820 bytes, checksum wrong under
// both rules) is refused within the first packets, by name, and its motors are left in
// damping: zero stiffness, damping gain on, in every leg motor.
TEST_F(RobotDaemonTest, UnknownFirmwareIsRefusedWithMotorsInDamping) {
  ExpectLog(spdlog::level::err, "820 bytes, checksum");
  ExpectLog(spdlog::level::warn, "dropped state packet");
  ExpectLog(spdlog::level::err, "matches neither the XOR rule");
  ExpectLog(spdlog::level::err, "refusing to drive the go1 robot, motors left in damping");
  KinematicGo1 robot({go1::StateLayout::k820, go1::CrcRule::kPlain}, /*corrupt_crc=*/true);
  FakeServer server;
  server.Start();
  const auto desc = testing::Go1Description();
  auto cfg = DaemonConfig(robot, server);
  UdpLinkBackend backend(cfg.link(), MakeCodec("go1", cfg.link()));
  ClientSession session(cfg.session(), desc);
  RobotDaemon daemon(cfg, desc, &backend, &session);
  const double t0 = MonotonicSeconds();
  EXPECT_EQ(daemon.Run(), 1);
  EXPECT_LT(MonotonicSeconds() - t0, 2.0);  // not the 5 s no-state timeout
  EXPECT_THAT(backend.link_error(), ::testing::HasSubstr("the first 50 go1 state packets"));
  EXPECT_EQ(backend.counters().received, 0u);
  const go1::LowCmd last = robot.last_command();
  for (int j = 0; j < kNumJoints; ++j) {
    const auto& m = last.motor[go1::WireMotorOfJoint(j)];
    EXPECT_EQ(m.mode, go1::kModeServo);
    EXPECT_EQ(m.kp, 0.f) << j;
    EXPECT_GT(m.kd, 0.f) << j;
  }
  for (int m = kNumJoints; m < go1::kNumMotors; ++m) EXPECT_EQ(last.motor[m].mode, go1::kModeDamping);
}

TEST_F(RobotDaemonTest, UnknownStateVariantNameIsAConfigError) {
  proto::LinkConfig link;
  link.set_go1_state("821-xor");
  EXPECT_THROW(MakeCodec("go1", link), ConfigError);
}

}  // namespace
}  // namespace morphd::clients
