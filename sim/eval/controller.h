// What the evaluation runner drives: anything that maps a reading to an action at 50 Hz.
// The model-based experts (sim/experts/) and the learned policy (models/) both implement it,
// so both are measured by the same code (sim/eval/runner.h).
#pragma once

#include <array>
#include <optional>
#include <string>

#include "proto/gait.h"
#include "proto/observation.h"
#include "proto/robot.h"
#include "sim/world/world.h"

namespace morphd::eval {

// The command of one tick: velocity (trunk frame) and gait.
struct Command {
  std::array<float, obs::kCommandDim> velocity{};  // vx (m/s), vy (m/s), wz (rad/s)
  Gait gait = Gait::kTrot;
  std::array<float, obs::kGaitDim> theta = GaitTheta(Gait::kTrot);
};

// Not thread-safe: one controller per episode runner.
class Controller {
 public:
  virtual ~Controller() = default;
  virtual std::string name() const = 0;
  // Starts an episode. `config` is privileged knowledge (robot, slope, seed) an expert may use;
  // a learned policy should look only at config.robot's profile.
  virtual void Reset(const sim::EpisodeConfig& config, const sim::SensorReading& first) = 0;
  // One control tick: `reading` is the simulator's full reading (privileged), `input` what the
  // policy sees (history already holds this tick's state), `command` the command. Returns the
  // joint targets relative to the default posture.
  virtual obs::Action Act(const sim::SensorReading& reading, const obs::PolicyInput& input,
                          const Command& command) = 0;
  // The gait clock value g in [0, 1) the last action was planned with, when the controller has
  // one; the gait-match metric then compares contacts with that clock's schedule directly.
  // Without it (a learned policy) the metric aligns the schedule's phase per window.
  virtual std::optional<double> gait_clock() const { return std::nullopt; }
  // Joint PD gains the controller wants instead of the description's (N m/rad, N m s/rad);
  // false = the description's. Asked after every Act; the runner applies changes before the
  // world steps.
  virtual bool PdGains(JointArray* kp, JointArray* kd) const { return false; }
  // RMS (rad, over ticks and joints) of a learner's action against a shadow labeller since the
  // last Reset, for controllers that measure one (sim/eval/labelled_execution.h).
  virtual std::optional<double> action_error_rms() const { return std::nullopt; }
};

}  // namespace morphd::eval
