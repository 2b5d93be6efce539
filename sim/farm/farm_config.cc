// The farm's config: its normal form, the command schedules and the checks RunFarm makes.
#include <cmath>
#include <stdexcept>

#include "proto/cli.h"
#include "proto/textproto.h"
#include "sim/farm/farm.h"
#include "sim/farm/farm_internal.h"
#include "sim/farm/farm_world.h"

namespace morphd::farm {

proto::FarmConfig Normalised(const proto::FarmConfig& in) {
  proto::FarmConfig c = in;
  if (c.group_size() == 0) {
    for (const auto& item : cli::SplitList(c.robots())) {
      const auto eq = item.find('=');
      auto* g = c.add_group();
      g->set_robot(item.substr(0, eq));
      if (eq != std::string::npos) {
        try {
          size_t used = 0;
          const int n = std::stoi(item.substr(eq + 1), &used);
          if (used != item.size() - eq - 1) throw std::invalid_argument("trailing");
          g->set_count(n);
        } catch (const std::exception&) {
          throw ConfigError("robots: '" + item + "' is not name=count");
        }
      }
    }
  }
  if (c.command_size() == 0) c.add_command();
  return c;
}

std::vector<Segment> Segments(const google::protobuf::RepeatedPtrField<proto::FarmCommand>& cs,
                              const std::string& where) {
  std::vector<Segment> out;
  double last = -1;
  for (const auto& c : cs) {
    const auto g = GaitFromName(c.gait());
    if (!g) throw ConfigError(where + ".gait must be trot, pronk, bound or pace, got '" + c.gait() + "'");
    if (!(c.start_s() >= 0) || c.start_s() < last)
      throw ConfigError(where + ".start_s must be >= 0 and ascending");
    if (!std::isfinite(c.vx()) || !std::isfinite(c.vy()) || !std::isfinite(c.wz()))
      throw ConfigError(where + ": vx, vy and wz must be finite");
    if (!(c.gait_frequency_hz() > 0)) throw ConfigError(where + ".gait_frequency_hz must be > 0");
    last = c.start_s();
    out.push_back({c.start_s(), c.vx(), c.vy(), c.wz(), c.gait(), *g, c.gait_frequency_hz()});
  }
  if (out.empty() || out.front().start_s > 0) {
    Segment s{0, 0, 0, 0, "trot", Gait::kTrot, 3.0};
    out.insert(out.begin(), s);
  }
  return out;
}

double ControlPeriod(const proto::FarmConfig& c) { return 1.0 / c.daemon().control_hz(); }

void ValidateFarmConfig(const proto::FarmConfig& in) {
  const proto::FarmConfig c = Normalised(in);
  if (c.clock() != "realtime" && c.clock() != "lockstep")
    throw ConfigError("clock must be realtime or lockstep, got '" + c.clock() + "'");
  if (!(c.duration_s() > 0 && c.duration_s() <= 24 * 3600)) throw ConfigError("duration_s must be in (0, 86400]");
  const double hz = c.daemon().control_hz();
  if (!(hz > 0 && hz <= 1000)) throw ConfigError("daemon.control_hz must be in (0, 1000]");
  const double period = 1.0 / hz;
  const double ws = c.world_step_s();
  const double n = ws / 0.0005, m = period / ws;
  if (!(ws >= 0.0005 && ws <= period) || std::abs(n - std::round(n)) > 1e-6 ||
      std::abs(m - std::round(m)) > 1e-6)
    throw ConfigError("world_step_s must be a multiple of 0.0005 s that divides the control period");
  if (!(c.lockstep_wait_s() > 0)) throw ConfigError("lockstep_wait_s must be > 0");
  if (!(c.lockstep_max_speed() >= 0)) throw ConfigError("lockstep_max_speed must be >= 0");
  if (!(c.daemon().session().answer_deadline_s() > 0))
    throw ConfigError("daemon.session.answer_deadline_s must be > 0");
  const auto& f = c.faults();
  if (!(f.loss() >= 0 && f.loss() < 1)) throw ConfigError("faults.loss must be in [0, 1)");
  if (!(f.delay_ms() >= 0) || !(f.jitter_ms() >= 0))
    throw ConfigError("faults.delay_ms and faults.jitter_ms must be >= 0");
  if (f.restart_at_s() >= 0 && !c.serve())
    throw ConfigError("faults.restart_at_s needs serve = true (the farm restarts its own server)");
  if (!(f.restart_down_s() >= 0)) throw ConfigError("faults.restart_down_s must be >= 0");
  if (!c.serve() && (c.tcp_port() == 0 || c.tcp_port() > 65535) &&
      c.daemon().session().server_size() == 0)
    throw ConfigError("tcp_port must be in [1, 65535]");
  int total = 0;
  for (int i = 0; i < c.group_size(); ++i) {
    const auto& g = c.group(i);
    const std::string where = "group[" + std::to_string(i) + "]";
    bool known = false;
    for (const auto& name : FarmRobotNames()) known = known || name == g.robot();
    if (!known) throw ConfigError(where + ".robot must be go1, stoch4 or stoch5, got '" + g.robot() + "'");
    if (g.count() < 0) throw ConfigError(where + ".count must be >= 0");
    if (!(std::abs(g.slope_deg()) < 45)) throw ConfigError(where + ".slope_deg must be in (-45, 45)");
    Segments(g.command_size() ? g.command() : c.command(), where + ".command");
    total += g.count();
  }
  if (total < 1 || total > 512) throw ConfigError("the farm needs 1 to 512 robots, got " + std::to_string(total));
}

}  // namespace morphd::farm
