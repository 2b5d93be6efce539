#include "sim/world/bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "proto/cli.h"
#include "proto/sim.pb.h"
#include "proto/textproto.h"
#include "sim/world/motions.h"
#include "sim/world/world.h"

namespace morphd::sim {
namespace {

using Clock = std::chrono::steady_clock;

struct Timing {
  double sim_s = 0, wall_s = 0, rtf = 0;
  double tick_p99_ms = 0, tick_max_ms = 0;  // one control tick (20 ms simulated)
  bool fallen = false;
  double distance_m = 0;  // trunk travel in x (the open-loop trot is not a controller)
};

Timing Measure(const proto::RobotDescription& robot, Motion motion, double dt, double seconds) {
  EpisodeConfig ep;
  ep.robot = robot;
  ep.options.physics_dt = dt;
  World w(ep);
  const int ticks = static_cast<int>(std::lround(seconds / w.control_dt()));
  std::vector<double> tick_ms;
  tick_ms.reserve(ticks);
  const double x0 = w.reading().base_pos_world.x();
  const auto t0 = Clock::now();
  for (int k = 0; k < ticks; ++k) {
    const auto a = Clock::now();
    w.StepAbsolute(MotionTargets(motion, w, k * w.control_dt()));
    tick_ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - a).count());
  }
  Timing t;
  t.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  t.sim_s = w.reading().time;
  t.rtf = t.sim_s / t.wall_s;
  std::sort(tick_ms.begin(), tick_ms.end());
  t.tick_p99_ms = tick_ms[std::min(tick_ms.size() - 1, static_cast<size_t>(0.99 * tick_ms.size()))];
  t.tick_max_ms = tick_ms.back();
  t.fallen = w.reading().fallen;
  t.distance_m = w.reading().base_pos_world.x() - x0;
  return t;
}

struct Creep {
  double settle_m = 0;     // along-slope trunk displacement in the first second (sag, pitch)
  double creep_m = 0;      // along-slope trunk displacement from t = 1 s to 1 s + seconds
  Eigen::Vector3d final = Eigen::Vector3d::Zero();  // m, trunk position at the end
  bool fallen = false;
  double wall_s = 0;
};

Creep MeasureCreep(const proto::RobotDescription& robot, double slope, double dt, double seconds) {
  EpisodeConfig ep;
  ep.robot = robot;
  ep.slope_deg = slope;
  ep.options.physics_dt = dt;
  const auto t0 = Clock::now();
  World w(ep);
  const double s = slope * 3.14159265358979323846 / 180.0;
  const Eigen::Vector3d along(std::cos(s), 0, std::sin(s));
  const Eigen::Vector3d p0 = w.reading().base_pos_world;
  Eigen::Vector3d p1 = p0;
  const int settle = static_cast<int>(std::lround(1.0 / w.control_dt()));
  const int ticks = settle + static_cast<int>(std::lround(seconds / w.control_dt()));
  for (int k = 0; k < ticks; ++k) {
    w.Step(obs::Action{});
    if (k + 1 == settle) p1 = w.reading().base_pos_world;
  }
  Creep c;
  c.settle_m = along.dot(p1 - p0);
  c.creep_m = along.dot(w.reading().base_pos_world - p1);
  c.final = w.reading().base_pos_world;
  c.fallen = w.reading().fallen;
  c.wall_s = std::chrono::duration<double>(Clock::now() - t0).count();
  return c;
}

std::string Num(double v) {
  std::ostringstream os;
  os.precision(6);
  os << v;
  return os.str();
}

std::string TimingJson(const Timing& t) {
  return "{\"rtf\": " + Num(t.rtf) + ", \"sim_s\": " + Num(t.sim_s) + ", \"wall_s\": " +
         Num(t.wall_s) + ", \"tick_p99_ms\": " + Num(t.tick_p99_ms) + ", \"tick_max_ms\": " +
         Num(t.tick_max_ms) + ", \"fallen\": " + (t.fallen ? "true" : "false") +
         ", \"distance_x_m\": " + Num(t.distance_m) + "}";
}

std::string CreepJson(const Creep& c) {
  return "{\"settle_m\": " + Num(c.settle_m) + ", \"creep_m\": " + Num(c.creep_m) +
         ", \"fallen\": " + (c.fallen ? "true" : "false") + ", \"wall_s\": " + Num(c.wall_s) + "}";
}

double LoadAverage() {
  std::ifstream f("/proc/loadavg");
  double l = -1;
  f >> l;
  return l;
}

}  // namespace

int RunSimBench(const std::vector<std::string>& args) {
  proto::SimBenchConfig cfg;
  const cli::VerbUsage usage{
      "bench sim", "[--json out.json] [flags]",
      "  Real-time factor per robot (one core), standing and trotting open-loop, at the fast\n"
      "  fixed step and at the 10x smaller reference step; standing creep on a slope against\n"
      "  the reference.\n"};
  if (auto rc = cli::ParseVerbArgs(usage, args, &cfg)) return *rc;
  if (!(cfg.seconds() > 0 && cfg.seconds() <= 600 && cfg.reference_seconds() > 0 &&
        cfg.reference_seconds() <= 600))
    return cli::UsageError(usage, "--seconds and --reference_seconds must be in (0, 600]");
  try {
    std::vector<std::string> robots;
    std::stringstream ss(cfg.robots());
    for (std::string r; std::getline(ss, r, ',');)
      if (!r.empty()) robots.push_back(r);
    const double dt = cfg.physics_dt(), ref = cfg.reference_dt();
    std::ostringstream js;
    js << "{\"bench\": \"sim\", \"integrator\": \"fixed-step semi-explicit Euler\", "
       << "\"physics_dt_s\": " << Num(dt) << ", \"reference_dt_s\": " << Num(ref)
       << ", \"trot\": \"open-loop sinusoidal diagonal-pair trot (sim/world/motions.h), not a "
          "controller\", \"cores\": 1, \"load_average_start\": "
       << Num(LoadAverage()) << ", \"robots\": {";
    bool first = true;
    for (const auto& name : robots) {
      const auto robot = LoadRobot(name);
      std::fprintf(stderr, "bench sim: %s ...\n", name.c_str());
      const Timing stand = Measure(robot, Motion::kStand, dt, cfg.seconds());
      const Timing trot = Measure(robot, Motion::kTrot, dt, cfg.seconds());
      const Timing stand_ref = Measure(robot, Motion::kStand, ref, cfg.reference_seconds());
      const Timing trot_ref = Measure(robot, Motion::kTrot, ref, cfg.reference_seconds());
      const Creep creep = MeasureCreep(robot, cfg.slope(), dt, cfg.seconds());
      const Creep creep_ref = MeasureCreep(robot, cfg.slope(), ref, cfg.seconds());
      js << (first ? "" : ", ") << "\"" << name << "\": {"
         << "\"stand\": " << TimingJson(stand) << ", \"trot\": " << TimingJson(trot)
         << ", \"stand_reference\": " << TimingJson(stand_ref)
         << ", \"trot_reference\": " << TimingJson(trot_ref)
         << ", \"stand_rtf_ratio_to_reference\": " << Num(stand.rtf / stand_ref.rtf)
         << ", \"trot_rtf_ratio_to_reference\": " << Num(trot.rtf / trot_ref.rtf)
         << ", \"slope_deg\": " << Num(cfg.slope())
         << ", \"creep\": " << CreepJson(creep) << ", \"creep_reference\": " << CreepJson(creep_ref)
         << ", \"creep_error_m\": " << Num(std::abs(creep.creep_m - creep_ref.creep_m))
         << ", \"final_position_error_m\": " << Num((creep.final - creep_ref.final).norm())
         << "}";
      first = false;
    }
    js << "}, \"load_average_end\": " << Num(LoadAverage()) << "}";
    std::printf("%s\n", js.str().c_str());
    if (!cfg.json().empty()) {
      std::ofstream f(cfg.json());
      if (!(f << js.str() << "\n")) throw std::runtime_error("cannot write " + cfg.json());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd bench sim: %s\n", e.what());
    return 1;
  }
}

}  // namespace morphd::sim
