// Executed action apart from the labelled one: the one mechanism behind DART noise, held-tick
// augmentation and DAgger (../shared/REFERENCE.md "When an imitation policy drifts"), and behind
// the open-loop / on-policy action error of a learned policy.
//
// At every tick the labeller (the expert) acts on the reading, its gait clock and velocity
// integral advancing as if it were in control, and its clean action is the label. What the
// world executes is, in this order:
//   1. the learner's action (a PolicyController) with probability `learner_fraction`, else the
//      label;                                                                 (DAgger when > 0)
//   2. with probability `hold_probability`, the action executed at the previous tick instead:
//      what the robot daemon applies when the server's answer is lost (clients/safety.h);
//   3. unless held, plus Gaussian noise of `noise_std` rad per joint.           (DART when > 0)
// With a learner present and learner_fraction 0 (expert executes), the learner runs in shadow:
// its action error against the label is the OPEN-LOOP error on the expert's own states; with
// learner_fraction 1 it is the ON-POLICY error on the states the learner visits.
// Not thread-safe: one per episode runner, like every Controller.
#pragma once

#include <cmath>
#include <memory>
#include <random>

#include "sim/eval/controller.h"

namespace morphd::eval {

struct ExecutionOptions {
  double learner_fraction = 0;  // in [0, 1]: ticks the learner's action is executed
  double hold_probability = 0;  // in [0, 1): ticks the previous executed action is held
  double noise_std = 0;         // rad, >= 0: Gaussian noise on the executed action
  uint64_t seed = 0;            // with the episode seed: which ticks, which noise
};

// Running sums of the learner's action error against the label (rad), over the ticks where
// both acted.
struct ActionError {
  double sum_sq = 0;   // sum over ticks and joints of (learner - label)^2
  double sum_abs = 0;  // sum over ticks and joints of |learner - label|
  long ticks = 0;
  double rms() const { return ticks ? std::sqrt(sum_sq / (ticks * double(obs::kActionDim))) : 0; }
  double mean_abs() const { return ticks ? sum_abs / (ticks * double(obs::kActionDim)) : 0; }
};

class LabelledExecution : public Controller {
 public:
  // `labeller` is required; `learner` may be null (then learner_fraction must be 0). Throws
  // std::invalid_argument for options out of range. Takes ownership of both.
  LabelledExecution(std::unique_ptr<Controller> labeller, std::unique_ptr<Controller> learner,
                    const ExecutionOptions& options);

  std::string name() const override;
  void Reset(const sim::EpisodeConfig& config, const sim::SensorReading& first) override;
  obs::Action Act(const sim::SensorReading& reading, const obs::PolicyInput& input,
                  const Command& command) override;
  // The labeller's clock only while it executes alone: a learner's gait is matched against the
  // schedule aligned per window, as in a plain policy evaluation (its phase is its own).
  std::optional<double> gait_clock() const override {
    if (options_.learner_fraction > 0) return std::nullopt;
    return labeller_->gait_clock();
  }
  // The labeller's gains while it executes alone; the description's once a learner acts (the
  // server and the daemons run the description's gains).
  bool PdGains(JointArray* kp, JointArray* kd) const override;
  std::optional<double> action_error_rms() const override {
    if (!learner_ || error_.ticks == 0) return std::nullopt;
    return error_.rms();
  }

  const obs::Action& label() const { return label_; }  // the last tick's clean label
  bool executed_learner() const { return executed_learner_; }
  bool held() const { return held_; }
  const ActionError& error() const { return error_; }  // since the last Reset

 private:
  std::unique_ptr<Controller> labeller_, learner_;
  ExecutionOptions options_;
  std::mt19937_64 rng_;
  obs::Action label_{}, executed_{};
  bool have_executed_ = false, executed_learner_ = false, held_ = false;
  ActionError error_;
};

}  // namespace morphd::eval
