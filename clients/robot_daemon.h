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
#include "proto/observation.h"

namespace morphd::clients {

// Projected gravity in the trunk frame from the trunk's orientation (w, x, y, z).
std::array<float, 3> ProjectedGravity(const std::array<float, 4>& quat_wxyz);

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
  RobotState state_;
};

}  // namespace morphd::clients
