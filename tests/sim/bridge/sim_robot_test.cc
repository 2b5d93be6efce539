// The simulated robots driven by the real robot daemon (clients/) over their real wires, with a
// server that answers, answers late, answers garbage, is killed and comes back: the robot
// must keep standing throughout (hold, crouch, blend back), and never fall.
#include "sim/bridge/sim_robot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <thread>

#include "clients/go1_wire.h"
#include "clients/probe.h"
#include "clients/robot_daemon.h"
#include "clients/udp_link.h"
#include "sim/world/world.h"
#include "tests/clients/fake_server.h"
#include "tests/support/log_checked_test.h"

namespace morphd::sim {
namespace {

using morphd::testing::FakeServer;
using clients::SafetyState;

class SimRobotTest : public morphd::testing::LogCheckedTest,
                     public ::testing::WithParamInterface<const char*> {};

void Sleep(double s) { std::this_thread::sleep_for(std::chrono::duration<double>(s)); }

TEST_P(SimRobotTest, StandsThroughLateGarbageKilledAndRestartedServer) {
  ExpectLog(spdlog::level::warn, "no answers for");
  ExpectLog(spdlog::level::warn, "ramping to crouch");
  ExpectLog(spdlog::level::warn, "safe pose reached");
  ExpectLog(spdlog::level::warn, "rejected action");
  ExpectLog(spdlog::level::warn, "server closed the connection");
  ExpectLog(spdlog::level::warn, "no session with");
  const std::string name = GetParam();
  const proto::RobotDescription robot = LoadRobot(name);
  SimRobotOptions opt;
  opt.wire = name;
  opt.port = 0;
  opt.status_every_s = 0;
  SimRobot sim(opt, robot);
  std::thread sim_thread([&] { sim.Run(); });

  FakeServer server;
  server.Start();
  proto::RobotDaemonConfig cfg;
  cfg.set_robot(name);
  cfg.mutable_link()->set_robot_port(sim.port());
  cfg.mutable_link()->set_rate_hz(name == "go1" ? 500 : 200);
  cfg.mutable_link()->set_state_timeout_s(0.2);
  cfg.mutable_session()->add_server()->set_tcp_port(server.tcp_port());
  cfg.mutable_safety()->set_stand_up_s(0.3);
  cfg.set_status_every_s(0);
  clients::UdpLinkBackend backend(cfg.link(), clients::MakeCodec(name, cfg.link()));
  clients::ClientSession session(cfg.session(), robot);
  clients::RobotDaemon daemon(cfg, robot, &backend, &session);
  std::thread daemon_thread([&] { daemon.Run(); });
  const auto& safety = daemon.safety();

  Sleep(1.5);  // stand-up, blend in, zero-action policy
  EXPECT_EQ(safety.state(), SafetyState::kActive);
  const double standing = sim.stats().base_height;
  EXPECT_GT(standing, 0.8 * robot.standing_height());

  server.set_mode(FakeServer::Mode::kLate);  // every answer 30 ms late: never this tick's
  server.set_delay_s(0.03);
  Sleep(1.0);
  EXPECT_NE(safety.state(), SafetyState::kActive);
  server.set_mode(FakeServer::Mode::kNaN);  // answers with a NaN target
  Sleep(0.8);
  server.Stop();  // killed
  Sleep(1.5);
  EXPECT_EQ(safety.state(), SafetyState::kSafe);
  const double crouched = sim.stats().base_height;
  EXPECT_LT(crouched, standing - 0.02);  // it really crouched
  server.set_mode(FakeServer::Mode::kAnswer);
  server.Start();  // restarted
  Sleep(3.0);  // reconnect back-off (<= 1 s) + blend (0.5 s), with margin for a loaded machine
  EXPECT_EQ(safety.state(), SafetyState::kActive);
  const double resumed = sim.stats().base_height;
  EXPECT_NEAR(resumed, standing, 0.03);

  daemon.RequestStop();
  daemon_thread.join();
  sim.RequestStop();
  sim_thread.join();
  const auto s = sim.stats();
  EXPECT_FALSE(s.fallen) << s.fall_reason;
  EXPECT_LT(s.max_tilt, 0.3);
  EXPECT_EQ(s.bad_packets, 0u);
  EXPECT_EQ(safety.counters().entered[static_cast<int>(SafetyState::kStopped)], 0u);
  EXPECT_GE(safety.counters().rejected_actions, 10u);  // the NaN answers
  std::printf("%s: standing %.3f m, crouched %.3f m, resumed %.3f m, min %.3f m, max tilt %.3f rad, "
              "sim %.1f s in %.1f s wall, %llu commands\n",
              name.c_str(), standing, crouched, resumed, s.min_height, s.max_tilt, s.sim_time,
              s.wall_time, static_cast<unsigned long long>(s.commands));
}

INSTANTIATE_TEST_SUITE_P(Robots, SimRobotTest, ::testing::Values("go1", "stoch5"));

// A Go1 firmware variant of LowState per run: the simulated Go1 speaks it, lying limp on the
// ground; the daemon (state variant "auto", as shipped) detects it, logs it, and stands the
// robot up (safety's stand-up from the measured pose), then holds it with the policy.
class SimGo1VariantTest : public morphd::testing::LogCheckedTest,
                          public ::testing::WithParamInterface<const char*> {};

proto::RobotDaemonConfig Go1DaemonConfig(uint16_t robot_port, uint16_t server_port) {
  proto::RobotDaemonConfig cfg;
  cfg.set_robot("go1");
  cfg.mutable_link()->set_robot_port(robot_port);
  cfg.mutable_link()->set_rate_hz(500);
  // These tests are about the wire, not the watchdog: a loaded 2-core machine has stalled the
  // real-time simulation for over 0.2 s (the other tests' timeout), which stops the robot.
  cfg.mutable_link()->set_state_timeout_s(1.0);
  cfg.mutable_session()->add_server()->set_tcp_port(server_port);
  cfg.mutable_safety()->set_stand_up_s(0.3);
  cfg.set_status_every_s(0);
  return cfg;
}

TEST_P(SimGo1VariantTest, DaemonDetectsTheVariantAndStandsTheRobotUp) {
  ExpectLog(spdlog::level::warn, "FALLEN");  // the limp start on the ground, before any command
  const std::string variant = GetParam();
  const proto::RobotDescription robot = LoadRobot("go1");
  SimRobotOptions opt;
  opt.port = 0;
  opt.status_every_s = 0;
  opt.go1_state = variant;
  opt.start_lying = true;
  SimRobot sim(opt, robot);
  std::thread sim_thread([&] { sim.Run(); });
  FakeServer server;
  server.Start();
  Sleep(1.0);  // it sinks to the ground
  auto cfg = Go1DaemonConfig(sim.port(), server.tcp_port());
  cfg.mutable_safety()->set_stand_up_s(1.0);
  clients::UdpLinkBackend backend(cfg.link(), clients::MakeCodec("go1", cfg.link()));
  clients::ClientSession session(cfg.session(), robot);
  clients::RobotDaemon daemon(cfg, robot, &backend, &session);
  std::thread daemon_thread([&] { daemon.Run(); });
  Sleep(2.5);  // detection (10 packets), stand-up 1 s, zero-action policy
  const auto standing = sim.stats();
  const SafetyState state = daemon.safety().state();
  daemon.RequestStop();
  daemon_thread.join();
  sim.RequestStop();
  sim_thread.join();
  EXPECT_EQ(state, SafetyState::kActive);
  EXPECT_LT(standing.engage_height, 0.6 * robot.standing_height());  // it was lying
  EXPECT_GT(standing.base_height, 0.8 * robot.standing_height());     // it stands
  EXPECT_LT(standing.max_tilt, 0.3);
  EXPECT_TRUE(standing.engaged);
  // (SimRobotStats::fallen is sticky and a limp start on the ground already counts as one.)
  EXPECT_THAT(backend.state_variant(), ::testing::HasSubstr(variant + " detected"));
  EXPECT_TRUE(Logged("go1 LowState: detected " + variant));
  EXPECT_EQ(backend.counters().bad_packets, 0u);
  EXPECT_GT(backend.counters().received, 500u);
  EXPECT_EQ(standing.bad_packets, 0u);
  std::printf("go1 %s: %s; lying %.3f m -> standing %.3f m (max tilt %.3f rad) at %.1f s, "
              "%llu states\n",
              variant.c_str(), backend.state_variant().c_str(), standing.engage_height,
              standing.base_height, standing.max_tilt, standing.sim_time,
              static_cast<unsigned long long>(backend.counters().received));
}

// An explicit link.go1_state overrides detection: configured for the 807-byte layout, the
// daemon refuses a Go1 sending 820-byte states, by name, and leaves its motors in damping.
using SimGo1RefusalTest = morphd::testing::LogCheckedTest;

TEST_F(SimGo1RefusalTest, ExplicitVariantThatDoesNotMatchIsRefusedWithMotorsInDamping) {
  ExpectLog(spdlog::level::err, "820 bytes, expected 807 (link.go1_state: \"807-xor\")");
  ExpectLog(spdlog::level::err, "refusing to drive the go1 robot, motors left in damping");
  ExpectLog(spdlog::level::warn, "dropped state packet");
  const proto::RobotDescription robot = LoadRobot("go1");
  SimRobotOptions opt;
  opt.port = 0;
  opt.status_every_s = 0;
  opt.go1_state = "820-plain";
  SimRobot sim(opt, robot);
  std::thread sim_thread([&] { sim.Run(); });
  FakeServer server;
  server.Start();
  auto cfg = Go1DaemonConfig(sim.port(), server.tcp_port());
  cfg.mutable_link()->set_go1_state("807-xor");
  clients::UdpLinkBackend backend(cfg.link(), clients::MakeCodec("go1", cfg.link()));
  clients::ClientSession session(cfg.session(), robot);
  clients::RobotDaemon daemon(cfg, robot, &backend, &session);
  const double t0 = clients::MonotonicSeconds();
  EXPECT_EQ(daemon.Run(), 1);
  const double took = clients::MonotonicSeconds() - t0;
  sim.RequestStop();
  sim_thread.join();
  const auto s = sim.stats();
  EXPECT_LT(took, 2.0);  // refused at once (50 packets), not after the 5 s state timeout
  EXPECT_TRUE(s.engaged);        // the damping command reached the robot ...
  EXPECT_EQ(s.max_kp, 0.0);      // ... with zero stiffness (it then lies down, as it should)
  EXPECT_EQ(backend.counters().received, 0u);
  EXPECT_GE(backend.counters().bad_packets, clients::kRefuseAfterPackets);
}

// `morphd-robot --probe` against a simulated robot that streams its state: never sends a byte,
// and reports the layout, checksum rule, rate, IMU and joints.
class SimProbeTest : public morphd::testing::LogCheckedTest,
                     public ::testing::WithParamInterface<const char*> {};

uint16_t FreeUdpPort() {
  clients::UdpSocket s;
  s.Open("127.0.0.1", 0);
  return s.local_port();
}

TEST_P(SimProbeTest, ProbeReportsTheStreamedStateWithoutSending) {
  const std::string param = GetParam();  // "go1:<variant>" or "stoch5"
  const std::string wire = param.substr(0, param.find(':'));
  const proto::RobotDescription robot = LoadRobot(wire);
  const uint16_t listen = FreeUdpPort();
  SimRobotOptions opt;
  opt.wire = wire;
  opt.port = 0;
  opt.status_every_s = 0;
  if (wire == "go1") opt.go1_state = param.substr(4);
  opt.stream_to = "127.0.0.1:" + std::to_string(listen);
  opt.stream_hz = 500;
  SimRobot sim(opt, robot);
  std::thread sim_thread([&] { sim.Run(); });
  proto::RobotDaemonConfig cfg;
  cfg.set_robot(wire);
  cfg.mutable_link()->set_local_port(listen);
  clients::ProbeOptions popt;
  popt.listen_s = 1.0;
  popt.bind_host = "127.0.0.1";
  std::string report;
  const int rc = clients::RunProbe(cfg, popt, &report);
  sim.RequestStop();
  sim_thread.join();
  std::printf("%s", report.c_str());
  EXPECT_EQ(rc, 0) << report;
  EXPECT_EQ(sim.stats().commands, 0u);  // the probe sent nothing
  EXPECT_THAT(report, ::testing::HasSubstr("sending nothing"));
  // The rate is measured, not assumed: 500 Hz asked, less when a loaded machine slows the sim.
  EXPECT_THAT(report, ::testing::ContainsRegex("\\([1-9][0-9]+\\.[0-9] Hz\\)"));
  EXPECT_THAT(report, ::testing::HasSubstr("bad 0"));
  EXPECT_THAT(report, ::testing::HasSubstr("FL knee"));
  EXPECT_THAT(report, ::testing::HasSubstr("IMU quaternion"));
  if (wire == "go1") {
    EXPECT_THAT(report, ::testing::HasSubstr(opt.go1_state + " detected"));
    EXPECT_EQ(report.find("bytes 807-819") != std::string::npos, opt.go1_state.rfind("820", 0) == 0);
  } else {
    EXPECT_THAT(report, ::testing::HasSubstr("Stoch 5 layout version 1"));
  }
}

INSTANTIATE_TEST_SUITE_P(Go1Variants, SimGo1VariantTest,
                         ::testing::Values("807-xor", "807-plain", "820-xor", "820-plain"));
INSTANTIATE_TEST_SUITE_P(Robots, SimProbeTest,
                         ::testing::Values("go1:807-xor", "go1:807-plain", "go1:820-xor",
                                           "go1:820-plain", "stoch5"));


}  // namespace
}  // namespace morphd::sim
