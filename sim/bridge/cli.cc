#include "sim/bridge/cli.h"

#include <csignal>
#include <cstdio>
#include <exception>
#include <string>

#include "proto/cli.pb.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "sim/bridge/sim_robot.h"
#include "sim/world/world.h"

namespace morphd::sim {
namespace {

SimRobot* g_robot = nullptr;
void OnSignal(int) {
  if (g_robot) g_robot->RequestStop();
}

int RunSimRobot(const std::vector<std::string>& args) {
  const cli::VerbUsage usage{
      "sim-robot", "[--robot go1|stoch5] [--port N] [--host ADDR] [--duration S] [--slope DEG]\n"
      "                        [--seed N] [--status S] [--go1-state 807-xor|807-plain|820-xor|820-plain]\n"
      "                        [--stream-to HOST:PORT] [--stream-hz N] [--start lying]",
      "  Runs a simulated robot in real time that speaks its real robot's low-level UDP wire\n"
      "  (go1: Unitree LowCmd/LowState; stoch5: morphd's Stoch 5 layout), so that\n"
      "  `morphd-robot` drives it exactly as it drives the hardware. At the end it prints one\n"
      "  line: sim-robot summary: fallen=..., min height, max tilt, distance.\n"};
  proto::SimRobotFlags flags;
  if (auto rc = cli::ParseVerbArgs(usage, args, nullptr, &flags)) return *rc;
  const std::string robot = flags.robot();
  if (robot != "go1" && robot != "stoch5")
    return cli::UsageError(usage, "--robot must be go1 or stoch5, not '" + robot + "'");
  if (flags.port() < -1 || flags.port() > 65535)
    return cli::UsageError(usage, "--port must be -1 (the robot's default) or 0..65535");
  if (!(flags.duration() >= 0) || !(flags.status() >= 0))
    return cli::UsageError(usage, "--duration and --status must be >= 0");
  if (flags.start() != "lying" && flags.start() != "standing")
    return cli::UsageError(usage, "--start must be lying or standing, not '" + flags.start() + "'");
  SimRobotOptions opt;
  opt.wire = robot;
  opt.bind_host = flags.host();
  opt.duration_s = flags.duration();
  opt.slope_deg = flags.slope();
  opt.seed = flags.seed();
  opt.status_every_s = flags.status();
  opt.go1_state = flags.go1_state();
  opt.stream_to = flags.stream_to();
  opt.stream_hz = flags.stream_hz();
  opt.start_lying = flags.start() == "lying";
  opt.port = static_cast<uint16_t>(flags.port() >= 0 ? flags.port() : (robot == "go1" ? 8007 : 8017));
  try {
    SimRobot sim(opt, LoadRobot(robot));
    g_robot = &sim;
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    sim.Run();
    g_robot = nullptr;
    const auto s = sim.stats();
    std::printf(
        "sim-robot summary: robot=%s fallen=%s%s%s sim_time=%.1fs wall=%.1fs commands=%llu "
        "bad_packets=%llu engage_height=%.3fm min_height=%.3fm final_height=%.3fm max_tilt=%.3frad "
        "distance_x=%.3fm\n",
        robot.c_str(), s.fallen ? "yes" : "no", s.fallen ? " reason=" : "",
        s.fallen ? s.fall_reason.c_str() : "", s.sim_time, s.wall_time,
        static_cast<unsigned long long>(s.commands), static_cast<unsigned long long>(s.bad_packets),
        s.engage_height, s.min_height > 1e8 ? 0.0 : s.min_height, s.base_height, s.max_tilt,
        s.x - s.start_x);
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd sim-robot: %s\n", e.what());
    return 1;
  }
}

}  // namespace

std::vector<cli::Verb> BridgeVerbs() {
  return {{"sim-robot", "run a simulated Go1 or Stoch 5 behind its real low-level UDP wire",
           RunSimRobot}};
}

}  // namespace morphd::sim
