#include "sim/eval/runner.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "proto/robot.h"

namespace morphd::eval {

EpisodeResult RunEpisode(sim::World& world, Controller& controller, const EpisodeSpec& spec,
                         const TickCallback& on_tick) {
  if (spec.commands.empty()) throw std::invalid_argument("EpisodeSpec.commands is empty");
  const auto wall0 = std::chrono::steady_clock::now();
  EpisodeResult result;
  sim::SensorReading reading = world.Reset(spec.world);
  result.randomization = world.randomization();
  controller.Reset(spec.world, reading);

  obs::HistoryBuilder history;
  history.Reset(reading.step);
  obs::PolicyInput input;
  input.profile = ProfileVector(spec.world.robot.profile());

  const double dt = world.control_dt();
  const int n_ticks = static_cast<int>(std::lround(spec.duration_s / dt));
  size_t seg = 0;
  double clock = 0;  // the runner's own reference clock, for controllers without one
  std::array<Eigen::Vector3d, kNumLegs> last_foot = reading.foot_pos_world;
  std::vector<TickRecord> ticks;
  ticks.reserve(n_ticks);
  bool custom_gains = false;
  JointArray applied_kp{}, applied_kd{};

  for (int step = 0; step < n_ticks; ++step) {
    while (seg + 1 < spec.commands.size() && spec.commands[seg + 1].start_s <= reading.time + 1e-9)
      ++seg;
    const CommandSegment& cs = spec.commands[seg];
    if (step > 0) history.Push(reading.step);
    history.Write(input.history);
    input.command = cs.command.velocity;
    input.gait = cs.command.theta;

    const obs::Action action = controller.Act(reading, input, cs.command);

    // Log this tick (the state the action was computed from).
    TickRecord t;
    t.time = reading.time;
    t.command = cs.command.velocity;
    t.gait = cs.command.gait;
    t.theta = cs.command.theta;
    t.gait_frequency = cs.gait_frequency;
    if (auto c = controller.gait_clock()) {
      t.clock = *c;
      t.clock_from_controller = true;
    } else {
      t.clock = clock;
    }
    t.lin_vel_body = reading.base_lin_vel_body;
    t.ang_vel_body = reading.base_ang_vel_body;
    t.rpy = reading.rpy;
    t.base_pos = reading.base_pos_world;
    t.base_height = reading.base_height;
    t.contact = reading.foot_contact;
    for (int leg = 0; leg < kNumLegs; ++leg)
      t.foot_slip[leg] = (step > 0 && reading.foot_contact[leg])
                             ? (reading.foot_pos_world[leg] - last_foot[leg]).norm() / dt
                             : 0.0;
    last_foot = reading.foot_pos_world;
    t.fallen = reading.fallen;
    ticks.push_back(t);
    if (reading.fallen) {
      result.fall_reason = reading.fall_reason;
      break;
    }
    if (on_tick && !on_tick(reading, input, cs.command, action, step)) break;

    history.RecordAction(action);
    clock += dt * cs.gait_frequency;
    clock -= std::floor(clock);
    // PD gains the controller asks for (or the description's again).
    JointArray kp{}, kd{};
    if (controller.PdGains(&kp, &kd)) {
      if (!custom_gains || kp != applied_kp || kd != applied_kd) {
        world.SetPdGains(kp, kd);
        applied_kp = kp;
        applied_kd = kd;
        custom_gains = true;
      }
    } else if (custom_gains) {
      world.SetPdGains(JointKp(spec.world.robot), JointKd(spec.world.robot));
      custom_gains = false;
    }
    reading = world.Step(action);
  }
  result.n_ticks = static_cast<int>(ticks.size());
  if (const auto e = controller.action_error_rms()) result.action_rms = *e;
  result.metrics = ComputeMetrics(ticks, spec.metrics);
  if (spec.keep_ticks) result.ticks = std::move(ticks);
  result.wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  return result;
}

}  // namespace morphd::eval
