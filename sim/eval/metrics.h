// The evaluation metrics of morphd, used for the experts, the learned policies and the farm:
// velocity tracking per axis, gait match, survival, foot slip and the time to settle after a
// gait change. They are computed from a per-tick log (TickRecord), so any controller and any
// source of ticks (simulated here, a robot log later) is measured the same way.
// Pure functions; thread-safe.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "proto/gait.h"
#include "proto/joints.h"

namespace morphd::eval {

// One control tick of an episode.
struct TickRecord {
  double time = 0;                               // s since the episode started
  std::array<float, 3> command{};                // vx, vy (m/s), wz (rad/s) commanded
  Gait gait = Gait::kTrot;                       // commanded gait
  std::array<float, 3> theta{};                  // its theta
  double gait_frequency = 0;                     // Hz, of the reference schedule
  double clock = 0;                              // reference clock g in [0, 1)
  bool clock_from_controller = false;            // g is the controller's own clock
  Eigen::Vector3d lin_vel_body = Eigen::Vector3d::Zero();  // (3) m/s, trunk frame
  Eigen::Vector3d ang_vel_body = Eigen::Vector3d::Zero();  // (3) rad/s, trunk frame
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();           // (3) rad
  Eigen::Vector3d base_pos = Eigen::Vector3d::Zero();      // (3) m, world
  double base_height = 0;                        // m above the terrain
  std::array<bool, kNumLegs> contact{};          // measured foot contact
  std::array<double, kNumLegs> foot_slip{};      // m/s, horizontal foot speed while in
                                                 // contact at this and the previous tick, else 0
  bool fallen = false;
};

struct MetricsOptions {
  double steady_after_s = 3.0;   // tracking and gait match ignore ticks before this time
  double duty = 0.5;             // stance fraction of the reference schedule
  double align_window_s = 2.0;   // phase alignment window when the clock is not the controller's
  double settle_threshold = 0.8; // one-cycle gait match that counts as settled
  int settle_cycles = 3;         // consecutive cycles above the threshold
};

struct EpisodeMetrics {
  bool survived = false;
  double fall_time = -1;                  // s, -1 when it survived
  double duration = 0;                    // s, simulated
  std::array<double, 3> mean_command{};   // over the steady part
  std::array<double, 3> mean_velocity{};  // vx, vy, wz over the steady part
  std::array<double, 3> mean_error{};     // mean(measured - command)
  std::array<double, 3> rms_error{};      // sqrt(mean((measured - command)^2))
  double gait_match = 0;                  // fraction of (tick, leg) agreeing with the schedule
  bool gait_match_aligned = false;        // the schedule's phase was aligned per window
  double foot_slip = 0;                   // m/s, mean horizontal speed of feet in contact
  double settle_cycles = -1;              // mean gait cycles to settle after a gait change
                                          // (-1: no change; +inf: one never settled)
  std::vector<double> settle_each;        // per change, in order
  int n_steady_ticks = 0;
};

// Whether leg `leg` is scheduled in stance at clock g (+ shift) for theta.
bool ScheduledStance(const std::array<float, 3>& theta, double clock, double shift, int leg,
                     double duty);

// Fraction of (tick, leg) pairs in ticks[begin, end) whose contact agrees with the schedule.
// With `align`, each window of `window_s` uses the phase shift (in 1/50 cycle steps) that
// agrees best; ticks with a different gait than ticks[begin]'s are still compared with their
// own gait's schedule.
double GaitMatch(const std::vector<TickRecord>& ticks, size_t begin, size_t end, bool align,
                 double window_s, double duty);

// All metrics of one episode. Every gait change (a tick whose commanded gait differs from the
// previous tick's) gives a settle time, measured within that gait's segment.
EpisodeMetrics ComputeMetrics(const std::vector<TickRecord>& ticks,
                              const MetricsOptions& options = {});

}  // namespace morphd::eval
