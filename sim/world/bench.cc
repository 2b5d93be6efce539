#include "sim/world/bench.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <sstream>

#include "proto/cli.h"
#include "proto/json.h"
#include "proto/results.pb.h"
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

double Num(double v) { return json::Significant(v, 6); }

proto::SimTiming TimingMessage(const Timing& t) {
  proto::SimTiming out;
  out.set_rtf(Num(t.rtf));
  out.set_sim_s(Num(t.sim_s));
  out.set_wall_s(Num(t.wall_s));
  out.set_tick_p99_ms(Num(t.tick_p99_ms));
  out.set_tick_max_ms(Num(t.tick_max_ms));
  out.set_fallen(t.fallen);
  out.set_distance_x_m(Num(t.distance_m));
  return out;
}

proto::SimCreep CreepMessage(const Creep& c) {
  proto::SimCreep out;
  out.set_settle_m(Num(c.settle_m));
  out.set_creep_m(Num(c.creep_m));
  out.set_fallen(c.fallen);
  out.set_wall_s(Num(c.wall_s));
  return out;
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
    proto::SimBench out;
    out.set_bench("sim");
    out.set_integrator("fixed-step semi-explicit Euler");
    out.set_physics_dt_s(Num(dt));
    out.set_reference_dt_s(Num(ref));
    out.set_trot("open-loop sinusoidal diagonal-pair trot (sim/world/motions.h), not a controller");
    out.set_cores(1);
    out.set_load_average_start(Num(LoadAverage()));
    for (const auto& name : robots) {
      const auto robot = LoadRobot(name);
      std::fprintf(stderr, "bench sim: %s ...\n", name.c_str());
      const Timing stand = Measure(robot, Motion::kStand, dt, cfg.seconds());
      const Timing trot = Measure(robot, Motion::kTrot, dt, cfg.seconds());
      const Timing stand_ref = Measure(robot, Motion::kStand, ref, cfg.reference_seconds());
      const Timing trot_ref = Measure(robot, Motion::kTrot, ref, cfg.reference_seconds());
      const Creep creep = MeasureCreep(robot, cfg.slope(), dt, cfg.seconds());
      const Creep creep_ref = MeasureCreep(robot, cfg.slope(), ref, cfg.seconds());
      proto::SimRobotBench& r = (*out.mutable_robots())[name];
      *r.mutable_stand() = TimingMessage(stand);
      *r.mutable_trot() = TimingMessage(trot);
      *r.mutable_stand_reference() = TimingMessage(stand_ref);
      *r.mutable_trot_reference() = TimingMessage(trot_ref);
      r.set_stand_rtf_ratio_to_reference(Num(stand.rtf / stand_ref.rtf));
      r.set_trot_rtf_ratio_to_reference(Num(trot.rtf / trot_ref.rtf));
      r.set_slope_deg(Num(cfg.slope()));
      *r.mutable_creep() = CreepMessage(creep);
      *r.mutable_creep_reference() = CreepMessage(creep_ref);
      r.set_creep_error_m(Num(std::abs(creep.creep_m - creep_ref.creep_m)));
      r.set_final_position_error_m(Num((creep.final - creep_ref.final).norm()));
    }
    out.set_load_average_end(Num(LoadAverage()));
    const std::string js = json::Print(out);
    std::printf("%s\n", js.c_str());
    if (!cfg.json().empty()) {
      std::ofstream f(cfg.json());
      if (!(f << js << "\n")) throw std::runtime_error("cannot write " + cfg.json());
    }
    return 0;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd bench sim: %s\n", e.what());
    return 1;
  }
}

}  // namespace morphd::sim
