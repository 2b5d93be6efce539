// morphd-robot: the robot-side daemon. One binary for every robot; --robot (or the config's
// `robot`) picks the low-level wire: go1 (Unitree LowCmd/LowState UDP) or stoch5 (morphd's
// Stoch 5 UDP layout). The same binary drives a simulated robot of sim/bridge/.
//
//   morphd-robot --config /etc/morphd/go1.txtpb [--dotted.field=value ...]
#include <csignal>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

#include "clients/probe.h"
#include "clients/robot_daemon.h"
#include "clients/session.h"
#include "clients/udp_link.h"
#include "proto/cli.h"
#include "proto/cli.pb.h"
#include "proto/client.pb.h"
#include "proto/logging.h"
#include "proto/robot.h"
#include "proto/textproto.h"

namespace {

morphd::clients::RobotDaemon* g_daemon = nullptr;
void OnSignal(int) {
  if (g_daemon) g_daemon->RequestStop();
}

}  // namespace

int main(int argc, char** argv) {
  using namespace morphd;
  std::vector<std::string> args(argv + 1, argv + argc);
  proto::RobotDaemonConfig config;
  proto::RobotFlags flags;
  const cli::VerbUsage usage{
      "", "[--config FILE] [--check] [--probe] [--dotted.field=value ...]",
      "  Drives one robot (Go1 or Stoch 5, real or simulated) with the policy served by a\n"
      "  morphd server, keeping it safe when the server is late or gone. --config names a\n"
      "  text-format RobotDaemonConfig (proto/client.proto); flags override it.\n"
      "  --probe listens on link.local_port for the robot's state without sending anything\n"
      "  (duration_s seconds, default 2) and prints its layout, checksum rule, packet rate, IMU\n"
      "  and joints; exit 1 if none decodes.\n"
      "  --session.server.host / .tcp_port are set in the file (repeated field).\n",
      "morphd-robot"};
  if (auto rc = cli::ParseVerbArgs(usage, args, &config, &flags)) return *rc;
  const bool check_only = flags.check(), probe = flags.probe();
  try {
    log::Setup(config.log());
    if (probe) {
      clients::ProbeOptions opt;
      if (config.duration_s() > 0) opt.listen_s = config.duration_s();
      std::string report;
      const int rc = clients::RunProbe(config, opt, &report);
      std::fputs(report.c_str(), stdout);
      return rc;
    }
    if (config.description().empty())
      throw ConfigError("description: the robot description file is required");
    const proto::RobotDescription robot = LoadRobotDescription(config.description());
    if (config.session().server_size() == 0) config.mutable_session()->add_server();
    if (check_only) {
      // Constructs everything (validating every field) without opening a socket.
      clients::UdpLinkBackend backend(config.link(), clients::MakeCodec(config.robot(), config.link()));
      clients::ClientSession session(config.session(), robot);
      clients::RobotDaemon daemon(config, robot, &backend, &session);
      std::printf("morphd-robot: config ok (%s, %d server(s), %s)\n", config.robot().c_str(),
                  config.session().server_size(), robot.name().c_str());
      return 0;
    }
    clients::UdpLinkBackend backend(config.link(), clients::MakeCodec(config.robot(), config.link()));
    clients::ClientSession session(config.session(), robot);
    clients::RobotDaemon daemon(config, robot, &backend, &session);
    g_daemon = &daemon;
    std::signal(SIGINT, OnSignal);
    std::signal(SIGTERM, OnSignal);
    const int rc = daemon.Run();
    g_daemon = nullptr;
    return rc;
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "morphd-robot: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd-robot: %s\n", e.what());
    return 1;
  }
}
