#include "sim/bridge/cli.h"

#include <csignal>
#include <cstdio>
#include <exception>
#include <string>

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

constexpr const char* kUsage =
    "usage: morphd sim-robot [--robot go1|stoch5] [--port N] [--host ADDR] [--duration S]\n"
    "                        [--slope DEG] [--seed N] [--status S]\n"
    "                        [--go1-state 807-xor|807-plain|820-xor|820-plain]\n"
    "                        [--stream-to HOST:PORT] [--stream-hz N] [--start lying]\n"
    "  Runs a simulated robot in real time that speaks its real robot's low-level UDP wire\n"
    "  (go1: Unitree LowCmd/LowState; stoch5: morphd's Stoch 5 layout), so that\n"
    "  `morphd-robot` drives it exactly as it drives the hardware. Ports default to 8007 (go1)\n"
    "  and 8017 (stoch5); --duration 0 runs until SIGINT/SIGTERM. At the end it prints one\n"
    "  line: sim-robot summary: fallen=..., min height, max tilt, distance.\n"
    "  --go1-state picks the firmware variant of the Go1's LowState (default 807-xor, as\n"
    "  free-dog-sdk; 820-plain is a Go1 on SDK 3.8.6). --stream-to also sends the state\n"
    "  unasked at --stream-hz (default 500) to that address, for `morphd-robot --probe`.\n"
    "  --start lying: limp on the ground until commanded (default standing: held by its own\n"
    "  controller until the first command).\n";

int RunSimRobot(const std::vector<std::string>& args) {
  if (cli::WantsHelp(args)) {
    std::printf("%s", kUsage);
    return 0;
  }
  SimRobotOptions opt;
  std::string robot = "go1";
  int port = -1;
  try {
    for (size_t i = 0; i < args.size(); ++i) {
      std::string a = args[i], v;
      const auto eq = a.find('=');
      if (eq != std::string::npos) {
        v = a.substr(eq + 1);
        a = a.substr(0, eq);
      } else if (i + 1 < args.size()) {
        v = args[++i];
      } else {
        throw ConfigError("flag " + a + " needs a value");
      }
      if (a == "--robot") robot = v;
      else if (a == "--port") port = std::stoi(v);
      else if (a == "--host") opt.bind_host = v;
      else if (a == "--duration") opt.duration_s = std::stod(v);
      else if (a == "--slope") opt.slope_deg = std::stod(v);
      else if (a == "--seed") opt.seed = std::stoull(v);
      else if (a == "--status") opt.status_every_s = std::stod(v);
      else if (a == "--go1-state") opt.go1_state = v;
      else if (a == "--stream-to") opt.stream_to = v;
      else if (a == "--stream-hz") opt.stream_hz = std::stod(v);
      else if (a == "--start") {
        if (v != "lying" && v != "standing")
          throw ConfigError("--start must be lying or standing, not '" + v + "'");
        opt.start_lying = v == "lying";
      }
      else throw ConfigError("unknown flag '" + a + "' (morphd sim-robot --help)");
    }
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "morphd sim-robot: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd sim-robot: bad flag value (%s)\n", e.what());
    return 2;
  }
  if (robot != "go1" && robot != "stoch5") {
    std::fprintf(stderr, "morphd sim-robot: --robot must be go1 or stoch5, not '%s'\n", robot.c_str());
    return 2;
  }
  opt.wire = robot;
  opt.port = static_cast<uint16_t>(port >= 0 ? port : (robot == "go1" ? 8007 : 8017));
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
