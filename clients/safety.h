// Joint-target safety and the server watchdog, one instance per robot, called once per 50 Hz
// control tick. Between the policy and the motors it:
//   - rejects an answered action with a NaN/Inf or any |a_j| > max_action_rad (counted; the
//     tick is treated as unanswered), so such a value never reaches a motor;
//   - clamps absolute joint targets to the robot's limits (proto/robot.h JointLower/Upper) and
//     limits their change per tick to max_step_rad (default: per joint, the description's
//     velocity limit x the 20 ms tick);
//   - runs the watchdog: kActive -> (no answer) kHold: keep the last targets -> (hold_s since the
//     last good answer) kRampToSafe: settle to the standing posture over settle_s, then ramp
//     to the crouch (or to zero stiffness, SAFE_DAMPING)
//     over ramp_s -> kSafe; answers returning in kRampToSafe/kSafe -> kBlendBack: back to the
//     standing posture over blend_s (answers watched, not applied) -> kActive. At start kStandUp moves from the measured pose
//     to the default posture over stand_up_s (at least,
//     and until reached within the rate limit), then -> kActive directly (the default posture
//     is where the policy's training episodes start; blending is for coming back from a crouch);
//   - stops (kStopped, latched: damping only) when |roll| or |pitch| > max_tilt_rad, or when
//     the robot's state is lost or not finite.
// Every transition is logged (logger "safety") and counted. Time is passed in by the caller
// (monotonic seconds), so tests drive it with a fake clock. Not thread-safe; no allocation
// after construction. Throws ConfigError from the constructor on an invalid config.
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <string_view>

#include "proto/client.pb.h"
#include "proto/observation.h"
#include "proto/robot.h"

namespace spdlog {
class logger;
}

namespace morphd::clients {

enum class SafetyState : int {
  kStandUp = 0,
  kActive = 1,
  kHold = 2,
  kRampToSafe = 3,
  kSafe = 4,
  kBlendBack = 5,
  kStopped = 6,
};
inline constexpr int kNumSafetyStates = 7;
std::string_view SafetyStateName(SafetyState s);

// What the motors get for one tick: absolute targets and PD gains in joint order.
struct JointCommand {
  JointArray q{};   // rad, absolute
  JointArray kp{};  // N m/rad
  JointArray kd{};  // N m s/rad
  bool damping = false;  // motors in damping mode (Go1 mode 0x00): q and kp are ignored
};

// The part of the measured state that safety reads.
struct SafetyInput {
  JointArray q{};           // rad, measured joint angles
  double roll = 0, pitch = 0;  // rad
  bool state_ok = true;     // false when the robot's state is lost/stale or not finite
};

struct SafetyCounters {
  uint64_t ticks = 0;
  uint64_t answered = 0;          // ticks with an accepted answer
  uint64_t unanswered = 0;        // ticks without one (late, lost, or rejected)
  uint64_t rejected_actions = 0;  // answers refused for NaN/Inf or out of range
  uint64_t clamped_joints = 0;    // joint targets clipped to the limits
  uint64_t rate_limited_joints = 0;  // joint targets slowed by the per-tick limit
  uint64_t transitions = 0;
  std::array<uint64_t, kNumSafetyStates> entered{};  // times each state was entered
  std::array<uint64_t, kNumSafetyStates> ticks_in{};  // ticks spent in each state
};

class SafetyController {
 public:
  SafetyController(const proto::SafetyConfig& config, const proto::RobotDescription& robot);

  // One control tick at monotonic time `now_s` (s). `answer` is the policy's action for this
  // tick (rad, relative to the default posture), or null when none arrived in time.
  // Returns the command for the motors; `applied_action()` is then the action actually
  // applied (targets minus default posture), which the observation history records.
  const JointCommand& Step(double now_s, const SafetyInput& in, const obs::Action* answer);

  // May be read from another thread (monitoring); everything else belongs to the Step thread.
  SafetyState state() const { return state_.load(std::memory_order_relaxed); }
  const SafetyCounters& counters() const { return counters_; }
  const obs::Action& applied_action() const { return applied_; }
  const JointCommand& command() const { return cmd_; }
  const JointArray& default_pose() const { return default_; }
  const JointArray& safe_pose() const { return crouch_; }

 private:
  void Enter(SafetyState s, double now_s, const char* why);
  bool Accept(const obs::Action& a);
  bool AtDefault() const;  // last targets at the default posture
  double RampTotal() const;  // s from kRampToSafe to kSafe (settle + ramp when crouching)
  // The four parts of Step, in order: take this tick's answer (true if accepted), move the
  // state machine, the targets of the state it is in, and those targets limited into cmd_.
  bool TakeAnswer(double now_s, const obs::Action* answer);
  void Transition(double now_s, const SafetyInput& in, bool state_ok, bool got);
  JointArray Target(double now_s, const SafetyInput& in, bool state_ok, bool* damping);
  void Send(const JointArray& target, bool damping);

  proto::SafetyConfig config_;
  JointArray default_{}, crouch_{}, lower_{}, upper_{};  // rad
  JointArray step_{};  // rad per tick, the rate limit of each joint
  static constexpr double kTickS = 0.02;  // the 50 Hz policy tick the rate limit is per
  JointArray kp_{}, kd_{}, damping_kd_{};               // gains in use
  std::atomic<SafetyState> state_{SafetyState::kStandUp};
  double state_since_ = 0;       // s, when the state was entered
  double last_answer_ = -1e300;  // s, time of the last accepted answer
  bool started_ = false;
  JointArray from_{};            // rad, targets when the current ramp/blend began
  double from_stiffness_ = 1;    // stiffness fraction when the current ramp/blend began
  double stiffness_ = 1;         // fraction of kp in use (SAFE_DAMPING ramps it to 0)
  JointArray policy_{};          // rad, absolute targets of the last accepted answer
  JointArray prev_{};            // rad, targets sent last tick
  JointCommand cmd_;
  obs::Action applied_{};
  SafetyCounters counters_;
  std::shared_ptr<spdlog::logger> log_;
};

}  // namespace morphd::clients
