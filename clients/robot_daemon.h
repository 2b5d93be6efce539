// The robot daemon's 50 Hz loop, on a monotonic clock: read the robot's latest state from its
// backend, build the observation with proto/observation.h's HistoryBuilder (the code the
// simulator and the dataset use), send it through the client session and wait for this
// tick's answer until SessionConfig.answer_deadline_s into the tick, pass the answer (or its
// absence) through the safety controller, write the joint command, record the applied action.
// Not thread-safe: Run() on one thread; RequestStop() from any thread or a signal handler.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>

#include "clients/backend.h"
#include "clients/safety.h"
#include "clients/session.h"
#include "proto/client.pb.h"
#include "proto/leg_kinematics.h"
#include "proto/observation.h"

namespace morphd::clients {

// What the robot's state packet says, as the observation step wants it (proto/observation.h
// MeasureStep turns it into the policy's numbers, the same function the simulator uses).
// Also advances `velocity` (the robot's trunk-velocity estimate, proto/leg_kinematics.h) by this
// state, its feet's loads the state's foot force times `foot_force_newtons_per_unit`
// (link.foot_force_newtons_per_unit), and puts the estimate in the measurement.
obs::Measurement ToMeasurement(const RobotState& state, kin::TrunkVelocityEstimator& velocity,
                               double foot_force_newtons_per_unit);

class RobotDaemon {
 public:
  // `backend` and `session` are borrowed and must outlive the daemon; both are started and
  // stopped by Run(). Throws ConfigError on a bad config.
  RobotDaemon(const proto::RobotDaemonConfig& config, const proto::RobotDescription& robot,
              RobotBackend* backend, ClientSession* session);

  // Runs until RequestStop() or config.duration_s. Returns 0, or 1 when the robot never sent
  // its state (after `first_state_timeout_s`).
  int Run(double first_state_timeout_s = 5.0);
  void RequestStop() { stop_ = true; }

  // The same loop for a caller that owns the clock (sim/farm/ drives many daemons, in real
  // time or in lockstep with a simulated world). Run() is Begin(), Tick() per period, End().
  // Begin: starts the backend and the session, waits for the robot's first state; false (both
  // stopped again) when none came within `first_state_timeout_s`, on RequestStop(), or when the
  // link refuses the robot (RobotBackend::link_error; the motors are then left in damping).
  bool Begin(double first_state_timeout_s = 5.0);
  // One control tick: read the state, build the observation, exchange it, waiting for the
  // answer until monotonic `answer_deadline_s`, pass it through safety at time `safety_now_s`
  // (< 0: the monotonic clock after the exchange), write the command, record the action.
  void Tick(double answer_deadline_s, double safety_now_s = -1);
  // Leaves the motors soft (zero stiffness, damping) and stops the session and the backend.
  void End();
  // Changes the velocity command (trunk frame: m/s, m/s, rad/s) and the gait from the next
  // tick on. Throws ConfigError for an unknown gait name.
  void SetCommand(double vx, double vy, double wz, const std::string& gait);
  // Whether the last Tick() called the server (false: no state, or stopped after a tilt).
  bool asked() const { return asked_; }
  // The policy input of the last tick (history, command, gait, profile).
  const obs::PolicyInput& input() const { return input_; }

  const SafetyController& safety() const { return safety_; }
  uint64_t ticks() const { return ticks_; }
  double max_tick_overrun_s() const { return max_overrun_s_; }

 private:
  void StatusLine(double t);

  proto::RobotDaemonConfig config_;
  proto::RobotDescription robot_;
  RobotBackend* backend_;
  ClientSession* session_;
  SafetyController safety_;
  obs::HistoryBuilder history_;
  obs::PolicyInput input_;
  JointArray default_{};
  std::atomic<bool> stop_{false};
  uint64_t ticks_ = 0;
  double max_overrun_s_ = 0;
  bool asked_ = false;
  kin::TrunkVelocityEstimator velocity_;  // the observation's estimate (layout 3)
  obs::StepState step_;
  RobotState state_;
};

}  // namespace morphd::clients
