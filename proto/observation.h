// The observation layout: which values, in which order and units, the policy sees. The
// simulator, the dataset collector, the clients and the policy all build it with this code.
// Its version travels in the session set-up, the dataset header and the model file; bump
// kLayoutVersion on any change. The tree is built for one layout (CMake MORPHD_OBS_LAYOUT,
// default 2, what the shipped models use).
//
// Layout 2 (since 2026-12-17; layout 1 had no trunk angular velocity, 51 floats a step).
// One history step (kStepDim = 54 floats), at control tick t:
//   [ 0,  3) projected gravity in the trunk frame (unit vector; (0,0,-1) when level)
//   [ 3,  6) trunk angular velocity in the trunk frame, rad/s (the IMU's gyroscope)
//   [ 6, 18) joint velocities, rad/s, joint order of proto/joints.h
//   [18, 30) joint positions minus the robot's default posture, rad
//   [30, 42) the action applied at tick t-1 (a_{t-1}), rad relative to the default posture
//   [42, 54) the action applied at tick t-2 (a_{t-2})
// Layout 3 (issue 13; MORPHD_OBS_LAYOUT=3): layout 2 with the trunk's linear velocity estimate
// (trunk frame, m/s; proto/leg_kinematics.h TrunkVelocityEstimator, from the loaded feet) after
// the angular velocity: [6, 9); the rest shifts by 3 (kStepDim = 57).
// The history is kHistoryLength = 4 steps, oldest first: [s_{t-3}, s_{t-2}, s_{t-1}, s_t].
// An action is 12 joint targets in rad relative to the default posture (no scaling).
#pragma once

#include <array>
#include <cstring>
#include <span>

#include "proto/joints.h"

namespace morphd::obs {

#ifndef MORPHD_OBS_LAYOUT
#define MORPHD_OBS_LAYOUT 2
#endif
inline constexpr int kLayoutVersion = MORPHD_OBS_LAYOUT;
static_assert(kLayoutVersion == 2 || kLayoutVersion == 3, "MORPHD_OBS_LAYOUT must be 2 or 3");
inline constexpr bool kHasLinVel = kLayoutVersion >= 3;
inline constexpr int kHistoryLength = 4;
inline constexpr int kGravity = 0;
inline constexpr int kAngVel = 3;
inline constexpr int kLinVel = kAngVel + 3;  // layout 3 only
inline constexpr int kJointVel = kAngVel + 3 + (kHasLinVel ? 3 : 0);
inline constexpr int kJointPos = kJointVel + kNumJoints;
inline constexpr int kLastAction = kJointPos + kNumJoints;
inline constexpr int kPrevAction = kLastAction + kNumJoints;
inline constexpr int kStepDim = kPrevAction + kNumJoints;  // 54 (layout 3: 57)
inline constexpr int kHistoryDim = kHistoryLength * kStepDim;  // 216 (layout 3: 228)
inline constexpr int kActionDim = kNumJoints;  // 12
inline constexpr int kProfileDim = 9;          // Table I, order of proto RobotProfile
inline constexpr int kCommandDim = 3;          // vx (m/s), vy (m/s), wz (rad/s), trunk frame
inline constexpr int kGaitDim = 3;             // theta = (phase, offset, bound)
static_assert(kStepDim == (kHasLinVel ? 57 : 54) && kHistoryDim == 4 * kStepDim);

using Action = std::array<float, kActionDim>;

// Everything the policy is conditioned on for one robot at one tick (physical units).
struct PolicyInput {
  std::array<float, kHistoryDim> history{};
  std::array<float, kProfileDim> profile{};
  std::array<float, kCommandDim> command{};
  std::array<float, kGaitDim> gait{};
};

// What a robot measures at one tick, before it becomes a history step.
struct StepState {
  std::array<float, 3> gravity{0.f, 0.f, -1.f};  // projected gravity, trunk frame
  std::array<float, 3> ang_vel{};                // trunk angular velocity, trunk frame, rad/s
  std::array<float, 3> lin_vel{};                // trunk linear velocity estimate, trunk frame, m/s
                                                 // (in the history from layout 3 on)
  std::array<float, kNumJoints> joint_vel{};     // rad/s
  std::array<float, kNumJoints> joint_pos_rel{}; // rad, position minus default posture
};

// What a robot's sensors report at one tick, as both the simulator (sim/world) and a robot's
// low-level link (clients/) give it.
struct Measurement {
  std::array<double, 4> quaternion{1, 0, 0, 0};  // trunk orientation in the world, (w, x, y, z), unit
  std::array<double, 3> gyro{};                  // trunk angular velocity in the trunk frame, rad/s
  std::array<double, kNumJoints> q{};            // joint angles, rad, joint order of proto/joints.h
  std::array<double, kNumJoints> dq{};           // joint velocities, rad/s
  // The trunk-velocity estimate, trunk frame, m/s: proto/leg_kinematics.h
  // TrunkVelocityEstimator's output for this tick (the caller runs it: it needs the robot's
  // geometry and the feet's loads).
  std::array<double, 3> lin_vel{};
};

// The robot state -> observation step: the one function the simulator (training data) and the
// robot daemon (deployment) both call, so the policy sees the same numbers from both.
// `default_q` is the robot's default posture (rad). Projected gravity is R^T (0, 0, -1) for the
// trunk rotation R of the quaternion, computed without forming R.
inline StepState MeasureStep(const Measurement& m, std::span<const double, kNumJoints> default_q) {
  StepState s;
  const double w = m.quaternion[0], x = m.quaternion[1], y = m.quaternion[2], z = m.quaternion[3];
  s.gravity = {static_cast<float>(-2 * (x * z - w * y)), static_cast<float>(-2 * (y * z + w * x)),
               static_cast<float>(-(1 - 2 * (x * x + y * y)))};
  for (int i = 0; i < 3; ++i) {
    s.ang_vel[i] = static_cast<float>(m.gyro[i]);
    s.lin_vel[i] = static_cast<float>(m.lin_vel[i]);
  }
  for (int j = 0; j < kNumJoints; ++j) {
    s.joint_vel[j] = static_cast<float>(m.dq[j]);
    s.joint_pos_rel[j] = static_cast<float>(m.q[j] - default_q[j]);
  }
  return s;
}

// Keeps the rolling 4-step history and the last two actions. Not thread-safe; one per robot.
// Per tick: Push(state) -> Write(history) -> policy -> RecordAction(action).
class HistoryBuilder {
 public:
  // Fills every slot with `state` and zero actions (the start of an episode or a session).
  void Reset(const StepState& state) {
    last_.fill(0.f);
    prev_.fill(0.f);
    StepState s = state;
    for (int i = 0; i < kHistoryLength; ++i) WriteStep(s, steps_[i]);
    filled_ = true;
  }
  // Appends the state measured at this tick (with the two most recent actions).
  void Push(const StepState& state) {
    if (!filled_) {
      Reset(state);
      return;
    }
    for (int i = 0; i + 1 < kHistoryLength; ++i) steps_[i] = steps_[i + 1];
    WriteStep(state, steps_[kHistoryLength - 1]);
  }
  // Records the action applied at this tick; it appears in the next Push.
  void RecordAction(std::span<const float, kActionDim> action) {
    prev_ = last_;
    std::memcpy(last_.data(), action.data(), sizeof(float) * kActionDim);
  }
  // Writes the history, oldest first (kHistoryDim floats).
  void Write(std::span<float, kHistoryDim> out) const {
    for (int i = 0; i < kHistoryLength; ++i)
      std::memcpy(out.data() + i * kStepDim, steps_[i].data(), sizeof(float) * kStepDim);
  }
  const Action& last_action() const { return last_; }

 private:
  void WriteStep(const StepState& s, std::array<float, kStepDim>& out) const {
    std::memcpy(out.data() + kGravity, s.gravity.data(), sizeof(float) * 3);
    std::memcpy(out.data() + kAngVel, s.ang_vel.data(), sizeof(float) * 3);
    if constexpr (kHasLinVel) std::memcpy(out.data() + kLinVel, s.lin_vel.data(), sizeof(float) * 3);
    std::memcpy(out.data() + kJointVel, s.joint_vel.data(), sizeof(float) * kNumJoints);
    std::memcpy(out.data() + kJointPos, s.joint_pos_rel.data(), sizeof(float) * kNumJoints);
    std::memcpy(out.data() + kLastAction, last_.data(), sizeof(float) * kNumJoints);
    std::memcpy(out.data() + kPrevAction, prev_.data(), sizeof(float) * kNumJoints);
  }

  std::array<std::array<float, kStepDim>, kHistoryLength> steps_{};
  Action last_{};  // a_{t-1}
  Action prev_{};  // a_{t-2}
  bool filled_ = false;
};

}  // namespace morphd::obs
