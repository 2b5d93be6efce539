#include "clients/robot_daemon.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <thread>

#include "proto/gait.h"
#include "proto/logging.h"
#include "proto/textproto.h"

namespace morphd::clients {

obs::Measurement ToMeasurement(const RobotState& state, kin::TrunkVelocityEstimator& velocity,
                               double foot_force_newtons_per_unit) {
  obs::Measurement m;
  for (int i = 0; i < 4; ++i) m.quaternion[i] = state.quaternion[i];
  for (int i = 0; i < 3; ++i) m.gyro[i] = state.gyro[i];
  m.q = state.q;
  m.dq = state.dq;
  std::array<double, kNumLegs> load;
  for (int leg = 0; leg < kNumLegs; ++leg)
    load[leg] = state.foot_force[leg] * foot_force_newtons_per_unit;
  const Eigen::Vector3d& v =
      velocity.Update(m.q, m.dq, Eigen::Vector3d(m.gyro[0], m.gyro[1], m.gyro[2]), load);
  m.lin_vel = {v.x(), v.y(), v.z()};
  return m;
}

RobotDaemon::RobotDaemon(const proto::RobotDaemonConfig& config,
                         const proto::RobotDescription& robot, RobotBackend* backend,
                         ClientSession* session)
    : config_(config),
      robot_(robot),
      backend_(backend),
      session_(session),
      safety_(config.safety(), robot),
      velocity_(robot) {
  if (!(config.control_hz() > 0 && config.control_hz() <= 1000))
    throw ConfigError("control_hz must be in (0, 1000]");
  const auto gait = GaitFromName(config.gait());
  if (!gait) throw ConfigError("gait must be trot, pronk, bound or pace, got '" + config.gait() + "'");
  if (const double s = config.link().foot_force_newtons_per_unit(); !(std::isfinite(s) && s > 0))
    throw ConfigError("link.foot_force_newtons_per_unit must be finite and > 0, got " +
                      std::to_string(s));
  input_.profile = ProfileVector(robot.profile());
  input_.command = {static_cast<float>(config.vx()), static_cast<float>(config.vy()),
                    static_cast<float>(config.wz())};
  input_.gait = GaitTheta(*gait);
  default_ = DefaultJointAngles(robot);
}

void RobotDaemon::StatusLine(double t) {
  const auto& c = safety_.counters();
  const auto s = session_->counters();
  const auto l = backend_->counters();
  log::Get("robot")->info(
      "t={:.1f}s state={} server={} answered={} late={} stale={} garbage={} sessions={} holds={} "
      "ramps={} rejected={} roll={:.2f} pitch={:.2f} link sent={} recv={} bad={}",
      t, SafetyStateName(safety_.state()), session_->server_index(), s.answered, s.late,
      s.stale, s.garbage + s.error_status, s.sessions,
      c.entered[static_cast<int>(SafetyState::kHold)],
      c.entered[static_cast<int>(SafetyState::kRampToSafe)], c.rejected_actions, state_.rpy[0],
      state_.rpy[1], l.sent, l.received, l.bad_packets);
}

void RobotDaemon::SetCommand(double vx, double vy, double wz, const std::string& gait) {
  const auto g = GaitFromName(gait);
  if (!g) throw ConfigError("gait must be trot, pronk, bound or pace, got '" + gait + "'");
  input_.command = {static_cast<float>(vx), static_cast<float>(vy), static_cast<float>(wz)};
  input_.gait = GaitTheta(*g);
}

bool RobotDaemon::Begin(double first_state_timeout_s) {
  auto logger = log::Get("robot");
  backend_->Start();
  session_->Start();
  // Wait for the robot's first state: nothing is commanded before it is known.
  const double t0 = MonotonicSeconds();
  while (!backend_->ReadState(&state_)) {
    if (const std::string why = backend_->link_error(); !why.empty()) {
      // The robot talks, but not in a format this daemon can trust: never drive it.
      logger->error("refusing to drive the {} robot, motors left in damping: {}", backend_->name(),
                    why);
      End();
      return false;
    }
    if (stop_ || MonotonicSeconds() - t0 > first_state_timeout_s) {
      logger->error("no state from the {} robot within {:.1f} s: check link.robot_host/port",
                    backend_->name(), first_state_timeout_s);
      session_->Stop();
      backend_->Stop();
      return false;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  logger->info("{} robot state received ({}); control loop at {} Hz", backend_->name(),
               backend_->state_variant(), config_.control_hz());
  return true;
}

void RobotDaemon::Tick(double answer_deadline_s, double safety_now_s) {
  const bool have = backend_->ReadState(&state_);
  SafetyInput in;
  in.state_ok = have;
  in.q = state_.q;
  in.roll = state_.rpy[0];
  in.pitch = state_.rpy[1];
  if (have) {
    step_ = obs::MeasureStep(
        ToMeasurement(state_, velocity_, config_.link().foot_force_newtons_per_unit()), default_);
    history_.Push(step_);
    history_.Write(input_.history);
  }
  std::optional<obs::Action> answer;
  asked_ = have && safety_.state() != SafetyState::kStopped;
  if (asked_) answer = session_->Exchange(input_, answer_deadline_s);
  const double now = safety_now_s >= 0 ? safety_now_s : MonotonicSeconds();
  const JointCommand& cmd = safety_.Step(now, in, answer ? &*answer : nullptr);
  backend_->WriteCommand(cmd);
  if (have) history_.RecordAction(safety_.applied_action());
  ++ticks_;
}

void RobotDaemon::End() {
  // Leave the motors soft: zero stiffness, damping on, for a few inner-loop periods.
  JointCommand soft = safety_.command();
  soft.kp.fill(0);
  soft.damping = true;
  backend_->WriteCommand(soft);
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  session_->Stop();
  backend_->Stop();
}

int RobotDaemon::Run(double first_state_timeout_s) {
  auto logger = log::Get("robot");
  if (!Begin(first_state_timeout_s)) return 1;
  const double period = 1.0 / config_.control_hz();
  const double deadline = std::min(config_.session().answer_deadline_s(), 0.9 * period);
  double next = MonotonicSeconds();
  const double start = next;
  double next_status = start + config_.status_every_s();
  while (!stop_ && (config_.duration_s() <= 0 || next - start < config_.duration_s())) {
    const double tick = next;
    Tick(tick + deadline);
    const double now = MonotonicSeconds();
    if (config_.status_every_s() > 0 && now >= next_status) {
      StatusLine(now - start);
      next_status += config_.status_every_s();
    }
    max_overrun_s_ = std::max(max_overrun_s_, now - (tick + period));
    next += period;
    if (now > next + period) next = now;  // far behind: skip, do not burst
    const double sleep = next - MonotonicSeconds();
    if (sleep > 0) std::this_thread::sleep_for(std::chrono::duration<double>(sleep));
  }
  StatusLine(MonotonicSeconds() - start);
  End();
  logger->info("stopped after {} ticks (worst tick overrun {:.1f} ms)", ticks_, 1e3 * max_overrun_s_);
  return 0;
}

}  // namespace morphd::clients
