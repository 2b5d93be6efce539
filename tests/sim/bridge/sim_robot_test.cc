// The simulated robots driven by the real robot daemon (clients/) over their real wires, with a
// server that answers, answers late, answers garbage, is killed and comes back: the robot
// must keep standing throughout (hold, crouch, blend back), and never fall.
#include "sim/bridge/sim_robot.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <thread>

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

}  // namespace
}  // namespace morphd::sim
