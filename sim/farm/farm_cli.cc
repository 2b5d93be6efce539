#include "sim/farm/farm_cli.h"

#include <cstdio>
#include <fstream>

#include "proto/cli.pb.h"
#include "proto/cli.h"
#include "proto/farm.pb.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "sim/eval/plot.h"
#include "sim/farm/farm.h"

namespace morphd::farm {
namespace {

bool WriteFile(const std::string& path, const std::string& text) {
  std::ofstream f(path);
  f << text;
  f.close();
  if (!f) std::fprintf(stderr, "morphd farm: cannot write %s\n", path.c_str());
  return static_cast<bool>(f);
}

}  // namespace

int RunFarmVerb(const std::vector<std::string>& argv) {
  proto::FarmConfig config;
  proto::FarmFlags flags;
  const cli::VerbUsage usage{
      "farm",
      "[--config farm.txtpb] [--check] [--robots go1=4,stoch4=2,stoch5=2]\n"
      "       [--clock realtime|lockstep] [--duration_s 10] [--faults.loss 0.2]\n"
      "       [--faults.restart_at_s 4] [--json out.json] [--plots PREFIX] [--dotted.flags]",
      "  Simulated Go1 / Stoch 4 / Stoch 5 robots, each through the real robot daemon (safety\n"
      "  watchdog, observation history, its own session and UDP socket), against a policy\n"
      "  server run in this process (default; restartable with --faults.restart_at_s) or at\n"
      "  --serve=false --host H --tcp_port P. Reports per robot and overall: round trip\n"
      "  p50/p90/p99/p99.9/max from the tick's intended time, sent = answered + late + lost,\n"
      "  watchdog holds / crouches / resumes, velocity tracking, gait match, falls. realtime:\n"
      "  worlds step on the wall clock; lockstep: each world waits for its robot's answer\n"
      "  (independent of the machine's speed, for CI). The in-process server binds\n"
      "  127.0.0.1 on free ports unless --server.* says otherwise. --check validates the\n"
      "  config, prints it and exits. Example config: sim/farm/configs/mixed.txtpb.\n"};
  if (auto rc = cli::ParseVerbArgs(usage, argv, &config, &flags)) return *rc;
  const bool check = flags.check();
  try {
    if (!config.log().has_level()) config.mutable_log()->set_level("warn");
    log::Setup(config.log());
    ValidateFarmConfig(config);
  } catch (const ConfigError& e) {
    return cli::UsageError(usage, e.what());
  }
  if (check) {
    std::printf("%sconfig ok\n", ToTextProto(config).c_str());
    return 0;
  }
  FarmReport report;
  try {
    report = RunFarm(config);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "morphd farm: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd farm: %s\n", e.what());
    return 1;
  }
  if (config.summary()) std::fputs(FarmSummary(report).c_str(), stdout);
  bool ok = true;
  if (config.json() == "-") std::fputs(FarmJson(report).c_str(), stdout);
  else if (!config.json().empty()) ok = WriteFile(config.json(), FarmJson(report)) && ok;
  if (!config.plots().empty()) {
    ok = WriteFile(config.plots() + "_latency.svg", LatencySvg(report)) && ok;
    for (const auto& r : report.robots) {
      std::string file = r.name;
      for (char& ch : file)
        if (ch == '#') ch = '_';
      ok = WriteFile(config.plots() + "_tracking_" + file + ".svg",
                     eval::VelocitySvg(r.log, "farm " + r.name + " (" + report.clock + ")")) && ok;
      ok = WriteFile(config.plots() + "_log_" + file + ".csv", eval::TickCsv(r.log)) && ok;
    }
  }
  return ok ? 0 : 1;
}

std::vector<cli::Verb> FarmVerbs() {
  return {{"farm", "simulated robots through the real daemon against a server (latency, faults)",
           RunFarmVerb}};
}

}  // namespace morphd::farm
