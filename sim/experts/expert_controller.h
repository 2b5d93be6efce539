// The model-based expert gait controller: one code path for every robot and gait, parameterised
// by the robot description and an ExpertConfig (proto/expert.proto).
//
// Per 50 Hz tick: gait clock (gait_clock.h) -> per-leg phase, run `lead` seconds ahead of the
// schedule -> foot targets in the trunk frame of the *desired* attitude (parallel to the terrain):
//   stance: the foot sweeps backward at the commanded velocity plus an integral of the velocity
//           error (and rotates against the yaw rate); its height is the nominal plus roll/pitch
//           rate damping and a late-stance push (pronk, bound);
//   swing:  from the lift-off point to a Raibert foothold (hip + v T_stance / 2 + k (v - v_cmd)),
//           with a sin(pi u) lift;
// -> analytic leg IK (leg_kinematics.h) -> weight feed-forward folded into the position targets
// (q -= J^T f / kp, f = the stance leg's share of m g in the desired frame) -> action.
// Slopes: the feet shift downhill by h tan(slope) so that the centre of mass stays over the
// support, and the feed-forward carries the along-slope part of the weight.
// The expert is privileged: it reads the simulator's true base velocity and the slope.
// Not thread-safe; one per episode runner.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>

#include "proto/expert.pb.h"
#include "sim/eval/controller.h"
#include "sim/experts/gait_clock.h"
#include "proto/leg_kinematics.h"

namespace morphd::experts {

// The shipped configuration (per-gait values and per-robot tuning), as text in the binary.
proto::ExpertConfig DefaultExpertConfig();

// The parameters in force for `robot` walking `gait` on a slope of `slope_deg` (every field set).
proto::ExpertGaitParams ResolveParams(const proto::ExpertConfig& config, const std::string& robot,
                                      Gait gait, double slope_deg);

class ExpertController : public eval::Controller {
 public:
  explicit ExpertController(proto::ExpertConfig config = DefaultExpertConfig());

  std::string name() const override { return "expert"; }
  void Reset(const sim::EpisodeConfig& config, const sim::SensorReading& first) override;
  obs::Action Act(const sim::SensorReading& reading, const obs::PolicyInput& input,
                  const eval::Command& command) override;
  std::optional<double> gait_clock() const override { return schedule_clock_; }
  // PD gains this controller wants (description's x kp_scale); true when they differ from the
  // description's. The runner applies them with World::SetPdGains.
  bool PdGains(JointArray* kp, JointArray* kd) const override;

  const proto::ExpertConfig& config() const { return config_; }
  const proto::ExpertGaitParams& params() const { return params_; }
  // Frequency (Hz) this expert uses for `gait` on the current robot and slope.
  double Frequency(Gait gait) const;
  // Foot targets of the last tick, trunk frame (m), for tests and plots.
  const std::array<Eigen::Vector3d, kNumLegs>& foot_targets() const { return target_; }

 private:
  void SelectGait(const eval::Command& command);
  // The parts of Act: the tick's shared quantities (and the velocity integrals' update), each
  // foot's target in stance or swing, the leg's joint targets (IK and weight feed-forward),
  // and the MORPHD_EXPERT_TRACE line.
  struct Tick;
  Tick BeginTick(const sim::SensorReading& r, const eval::Command& command);
  void StanceFoot(int leg, const Eigen::Vector3d& nom, const Tick& f, const Eigen::Vector3d& w);
  void SwingFoot(int leg, const Eigen::Vector3d& nom, const Tick& f);
  Eigen::Vector3d LegJoints(int leg, const Tick& f) const;
  void Trace(const sim::SensorReading& r, const Tick& f) const;

  proto::ExpertConfig config_;
  proto::RobotDescription robot_;
  double slope_ = 0;                 // rad, + = uphill along world +x
  double dt_ = 0.02;                 // s, control period
  double leg_length_ = 0;            // m, thigh + shank
  double mass_ = 0;                  // kg, whole robot
  double height_ = 0;                // m, nominal foot-centre depth below the trunk origin
  std::array<kin::LegGeometry, kNumLegs> legs_;
  JointArray q_default_{}, lower_{}, upper_{}, kp_{}, kd_{};
  std::array<Eigen::Vector3d, kNumLegs> nominal_;  // (3) m, trunk frame, before slope shift
  std::array<Eigen::Vector3d, kNumLegs> target_;   // (3) m, trunk frame, current foot targets
  std::array<Eigen::Vector3d, kNumLegs> liftoff_;  // (3) m, trunk frame, target at swing start
  std::array<bool, kNumLegs> in_stance_{};
  GaitClock clock_;
  Gait gait_ = Gait::kTrot;
  bool gait_set_ = false;
  proto::ExpertGaitParams params_;
  Eigen::Vector2d vel_integral_ = Eigen::Vector2d::Zero();  // (2) m/s, sweep correction
  double yaw_integral_ = 0;                                 // rad/s
  double time_ = 0;                                         // s since Reset
  double schedule_clock_ = 0;
};

}  // namespace morphd::experts
