#include "clients/safety.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "proto/logging.h"
#include "proto/textproto.h"

namespace morphd::clients {
namespace {

// Times compare with a microsecond of slack, so a tick that lands on a deadline up to
// rounding counts as having reached it.
constexpr double kEps = 1e-6;
double Frac(double t, double span) {
  return span <= kEps ? 1.0 : std::clamp(t / span + kEps, 0.0, 1.0);
}

void Require(bool ok, const std::string& what) {
  if (!ok) throw ConfigError("safety config: " + what);
}

}  // namespace

std::string_view SafetyStateName(SafetyState s) {
  switch (s) {
    case SafetyState::kStandUp: return "stand_up";
    case SafetyState::kActive: return "active";
    case SafetyState::kHold: return "hold";
    case SafetyState::kRampToSafe: return "ramp_to_safe";
    case SafetyState::kSafe: return "safe";
    case SafetyState::kBlendBack: return "blend_back";
    case SafetyState::kStopped: return "stopped";
  }
  return "?";
}

SafetyController::SafetyController(const proto::SafetyConfig& config,
                                   const proto::RobotDescription& robot)
    : config_(config), log_(log::Get("safety")) {
  Require(config.max_step_rad() >= 0, "max_step_rad must be >= 0 (0 = from the joint speed limits)");
  Require(config.max_action_rad() > 0, "max_action_rad must be > 0");
  Require(config.hold_s() >= 0, "hold_s must be >= 0");
  Require(config.ramp_s() > 0, "ramp_s must be > 0");
  Require(config.settle_s() >= 0, "settle_s must be >= 0");
  Require(config.blend_s() > 0, "blend_s must be > 0");
  Require(config.stand_up_s() >= 0, "stand_up_s must be >= 0");
  Require(config.max_tilt_rad() > 0, "max_tilt_rad must be > 0");
  Require(config.gain_scale() > 0, "gain_scale must be > 0");
  Require(config.damping_kd() >= 0, "damping_kd must be >= 0");
  if (auto e = ValidateRobotDescription(robot); !e.empty())
    throw ConfigError("safety: robot description: " + e);
  default_ = DefaultJointAngles(robot);
  lower_ = JointLower(robot);
  upper_ = JointUpper(robot);
  kp_ = JointKp(robot);
  kd_ = JointKd(robot);
  const JointArray speed = JointVelocity(robot);  // rad/s
  for (int j = 0; j < kNumJoints; ++j) {
    step_[j] = config.max_step_rad() > 0 ? config.max_step_rad() : speed[j] * kTickS;
    kp_[j] *= config.gain_scale();
    kd_[j] *= config.gain_scale();
    damping_kd_[j] = config.damping_kd() > 0 ? config.damping_kd() : kd_[j];
    double c = default_[j];
    if (j % kJointsPerLeg == static_cast<int>(JointKind::kHip)) c += config.crouch_hip_offset_rad();
    if (j % kJointsPerLeg == static_cast<int>(JointKind::kKnee)) c += config.crouch_knee_offset_rad();
    crouch_[j] = std::clamp(c, lower_[j], upper_[j]);
  }
  cmd_.q = default_;
  cmd_.kp = kp_;
  cmd_.kd = kd_;
}

double SafetyController::RampTotal() const {
  return config_.safe_mode() == proto::SAFE_DAMPING ? config_.ramp_s()
                                                    : config_.settle_s() + config_.ramp_s();
}

bool SafetyController::AtDefault() const {
  for (int j = 0; j < kNumJoints; ++j)
    if (std::abs(prev_[j] - std::clamp(default_[j], lower_[j], upper_[j])) > 1e-6) return false;
  return true;
}

bool SafetyController::Accept(const obs::Action& a) {
  for (float v : a) {
    if (!std::isfinite(v) || std::abs(v) > config_.max_action_rad()) {
      const uint64_t n = ++counters_.rejected_actions;
      if (n <= 5 || n % 100 == 0)
        log_->warn("rejected action #{}: value {} is not finite or beyond +-{} rad", n, v,
                   config_.max_action_rad());
      return false;
    }
  }
  return true;
}

void SafetyController::Enter(SafetyState s, double now_s, const char* why) {
  const SafetyState old = state_.load();
  state_ = s;
  state_since_ = now_s;
  from_ = prev_;
  from_stiffness_ = stiffness_;
  ++counters_.transitions;
  ++counters_.entered[static_cast<int>(s)];
  const auto level = (s == SafetyState::kStopped) ? spdlog::level::err
                     : (s == SafetyState::kRampToSafe || s == SafetyState::kSafe)
                         ? spdlog::level::warn
                         : spdlog::level::info;
  log_->log(level, "{} -> {} at t={:.3f}s: {}", SafetyStateName(old), SafetyStateName(s), now_s,
            why);
}

bool SafetyController::TakeAnswer(double now_s, const obs::Action* answer) {
  // Accepted only when finite and in range; never reaches a motor otherwise.
  const bool got = answer != nullptr && Accept(*answer);
  if (got) {
    for (int j = 0; j < kNumJoints; ++j) policy_[j] = default_[j] + (*answer)[j];
    last_answer_ = now_s;
    ++counters_.answered;
  } else {
    ++counters_.unanswered;
  }
  return got;
}

void SafetyController::Transition(double now_s, const SafetyInput& in, bool state_ok, bool got) {
  const double t = now_s - state_since_;
  if (state_ != SafetyState::kStopped) {
    if (!state_ok) {
      Enter(SafetyState::kStopped, now_s, "robot state lost or not finite: damping");
    } else if (std::abs(in.roll) > config_.max_tilt_rad() ||
               std::abs(in.pitch) > config_.max_tilt_rad()) {
      const std::string why = fmt::format("tilt roll={:.2f} pitch={:.2f} rad beyond {:.2f}: damping",
                                          in.roll, in.pitch, config_.max_tilt_rad());
      Enter(SafetyState::kStopped, now_s, why.c_str());
    }
  }
  switch (state_.load()) {
    case SafetyState::kStandUp:
      if (t + kEps >= config_.stand_up_s() && AtDefault())
        // Standing at the default posture (action 0) is where every episode of the policy's
        // training data starts, so the policy takes over directly (rate-limited); a blend
        // would feed it applied actions it never produced (measured: 3 of 4 simulated Go1s
        // fell during a 0.5 s blend-in, none without).
        Enter(got ? SafetyState::kActive : SafetyState::kHold, now_s,
              got ? "standing; policy in control" : "standing; no answer yet");
      break;
    case SafetyState::kActive:
      if (!got) Enter(SafetyState::kHold, now_s, "no answer for this tick: holding");
      break;
    case SafetyState::kHold:
      if (got) {
        Enter(SafetyState::kActive, now_s, "answers resumed");
      } else if (t + kEps >= config_.hold_s()) {
        Enter(SafetyState::kRampToSafe, now_s,
              config_.safe_mode() == proto::SAFE_DAMPING ? "server silent: ramping to damping"
                                                         : "server silent: ramping to crouch");
      }
      break;
    case SafetyState::kRampToSafe:
      if (got) Enter(SafetyState::kBlendBack, now_s, "answers returned: blending back");
      else if (t + kEps >= RampTotal()) Enter(SafetyState::kSafe, now_s, "safe pose reached");
      break;
    case SafetyState::kSafe:
      if (got) Enter(SafetyState::kBlendBack, now_s, "answers returned: blending back");
      break;
    case SafetyState::kBlendBack:
      if (!got && now_s - last_answer_ + kEps >= config_.hold_s())
        Enter(SafetyState::kRampToSafe, now_s, "server silent while blending: ramping down");
      else if (t + kEps >= config_.blend_s())
        Enter(got ? SafetyState::kActive : SafetyState::kHold, now_s, "blended back");
      break;
    case SafetyState::kStopped:
      break;
  }
}

JointArray SafetyController::Target(double now_s, const SafetyInput& in, bool state_ok,
                                    bool* damping_out) {
  const double ts = now_s - state_since_;
  const bool damping_mode = config_.safe_mode() == proto::SAFE_DAMPING;
  JointArray target = prev_;
  bool damping = false;
  auto lerp = [](const JointArray& a, const JointArray& b, double w) {
    JointArray r{};
    for (int j = 0; j < kNumJoints; ++j) r[j] = a[j] + w * (b[j] - a[j]);
    return r;
  };
  switch (state_.load()) {
    case SafetyState::kStandUp:
      target = lerp(from_, default_, Frac(ts, config_.stand_up_s()));
      stiffness_ = 1;
      break;
    case SafetyState::kActive:
      target = policy_;
      stiffness_ = 1;
      break;
    case SafetyState::kHold:
      target = from_;
      break;
    case SafetyState::kRampToSafe: {
      const double w = Frac(ts, config_.ramp_s());
      if (damping_mode) {
        target = from_;
        stiffness_ = from_stiffness_ * (1 - w);
      } else {
        const double settle = config_.settle_s();
        const double ws = settle > 0 ? Frac(ts, settle) : 1.0;
        target = ts < settle ? lerp(from_, default_, ws)
                             : lerp(settle > 0 ? default_ : from_, crouch_,
                                    Frac(ts - settle, config_.ramp_s()));
        stiffness_ = from_stiffness_ + ws * (1 - from_stiffness_);
      }
      break;
    }
    case SafetyState::kSafe:
      if (damping_mode) {
        target = from_;
        stiffness_ = 0;
        damping = true;
      } else {
        target = crouch_;
        stiffness_ = 1;
      }
      break;
    case SafetyState::kBlendBack: {
      // Back to the standing posture first, then the policy takes over directly, as after the
      // stand-up: a blend into the policy's targets feeds it applied actions it never produced
      // (a simulated Go1 resuming from the crouch that way fell 1 s after the handover).
      const double w = Frac(ts, config_.blend_s());
      target = lerp(from_, default_, w);
      stiffness_ = from_stiffness_ + w * (1 - from_stiffness_);
      break;
    }
    case SafetyState::kStopped:
      target = state_ok ? in.q : prev_;
      stiffness_ = 0;
      damping = true;
      break;
  }
  *damping_out = damping;
  return target;
}

void SafetyController::Send(const JointArray& target, bool damping) {
  // Limits, then rate limit, then limits again (the previous target may lie outside them).
  for (int j = 0; j < kNumJoints; ++j) {
    const double step = step_[j];
    double q = target[j];
    if (!std::isfinite(q)) q = prev_[j];  // cannot happen by construction; never pass NaN on
    if (q < lower_[j] || q > upper_[j]) {
      ++counters_.clamped_joints;
      q = std::clamp(q, lower_[j], upper_[j]);
    }
    if (state_ != SafetyState::kStopped) {
      const double d = q - prev_[j];
      if (std::abs(d) > step) {
        ++counters_.rate_limited_joints;
        q = prev_[j] + (d > 0 ? step : -step);
      }
    }
    q = std::clamp(q, lower_[j], upper_[j]);
    cmd_.q[j] = q;
    cmd_.kp[j] = kp_[j] * stiffness_;
    cmd_.kd[j] = damping ? damping_kd_[j] : kd_[j];
    applied_[j] = static_cast<float>(q - default_[j]);
  }
  cmd_.damping = damping;
  prev_ = cmd_.q;
}

const JointCommand& SafetyController::Step(double now_s, const SafetyInput& in,
                                           const obs::Action* answer) {
  ++counters_.ticks;
  bool state_ok = in.state_ok;
  for (double v : in.q) state_ok = state_ok && std::isfinite(v);
  state_ok = state_ok && std::isfinite(in.roll) && std::isfinite(in.pitch);
  if (!started_) {
    prev_ = state_ok ? in.q : default_;
    started_ = true;
    state_ = SafetyState::kStandUp;
    state_since_ = now_s;
    from_ = prev_;
    ++counters_.entered[static_cast<int>(state_.load())];
    log_->info("start at t={:.3f}s: stand_up, moving to the default posture", now_s);
  }
  const bool got = TakeAnswer(now_s, answer);
  Transition(now_s, in, state_ok, got);
  bool damping = false;
  const JointArray target = Target(now_s, in, state_ok, &damping);
  Send(target, damping);
  ++counters_.ticks_in[static_cast<int>(state_.load())];
  return cmd_;
}

}  // namespace morphd::clients
