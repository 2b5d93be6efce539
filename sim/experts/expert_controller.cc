#include "sim/experts/expert_controller.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "proto/terrain.h"
#include "proto/textproto.h"

namespace morphd::experts {
namespace {

constexpr double kGravity = 9.81;

// The shipped tuning. Lengths are fractions of the leg length L (Go1 0.426 m, Stoch 4 0.644 m,
// Stoch 5 0.70 m). Starting points from ../shared/REFERENCE.md.
constexpr const char* kDefaultConfig = R"pb(
  # The two cells tuned at softer joints (kp_scale < 1: Go1 and Stoch 4 uphill bound) run at the
  # description's gains with each tick's targets converted to give the softer gains' torque
  # (proto/expert.proto): their samples' labels are then what a policy must output.
  gain_equivalent_targets: true
  defaults {
    frequency: 3.0 swing_height: 0.16 push: 0.0 push_start: 0.5 kp_scale: 1.0
    pitch_rate_gain: 0.0 roll_rate_gain: 0.0 height: 1.0 slope_shift: 1.0 lead: 0.02
    foothold_gain: 0.03 lateral_foothold_gain: 0.08 velocity_integral_gain: 2.0
    pitch_offset: 0.0 touchdown_depth: 0.0 swing_roll_compensation: 1.0
    swing_pitch_compensation: 1.0 stance_width: 1.0 yaw_feedforward: 1.0
    velocity_feedforward: 1.0
  }
  trot { frequency: 3.0 }
  pace { frequency: 5.0 stance_width: 0.5 }
  pronk {
    frequency: 3.9 swing_height: 0.122 push: 0.1 push_start: 0.3 touchdown_depth: 0.029
    foothold_gain: 0.058 lateral_foothold_gain: 0.057 roll_rate_gain: 0.029
    pitch_rate_gain: 0.035 height: 0.89
  }
  bound { frequency: 5.2 push: 0.03 push_start: 0.5 swing_pitch_compensation: 0.0 }
  overrides { robot: "stoch4" gait: "trot" params { frequency: 2.7 } }
  overrides { robot: "stoch5" gait: "trot" params { frequency: 2.5 } }
  overrides { robot: "stoch5" gait: "" params { lateral_foothold_gain: 0.13 } }
  # Uphill pronk (random search over the three robots, 2 seeds x 8 s; confirmed on 4 x 10 s:
  # Go1 match 0.79 -> 0.88, Stoch 5 0.75 -> 0.89): a larger downhill foot shift, the nose held
  # 2.5 degrees below the slope, a lower swing that ends below the nominal height, a faster
  # velocity integral. Stoch 4 has its own override below.
  overrides { robot: "" gait: "pronk" terrain: "slope" params {
    frequency: 4.125 slope_shift: 1.943 pitch_offset: 0.044 swing_height: 0.0818
    push_start: 0.392 pitch_rate_gain: 0.0297 velocity_integral_gain: 3.17 foothold_gain: 0.0506
    touchdown_depth: 0.0443 } }
  # Pronk's push is a jump: its flight time needs about the same take-off speed whatever the
  # size, so the fraction of L shrinks on the longer legs (0.04 m on every robot).
  overrides { robot: "stoch4" gait: "pronk" params { push: 0.06 } }
  overrides { robot: "stoch5" gait: "pronk" params { push: 0.06 } }
  # Stoch 4 uphill pronk: a cycle of exactly 12 control ticks (50 / 12 Hz). At 4.206 Hz (11.9
  # ticks) the 50 Hz targets sampled the late-stance push ramp at a stance progress that drifted
  # by a tick every ~9 cycles, the last push target varied by up to 2x, and so did the flight:
  # touch-downs came 0-5 ticks late (match 0.78). On whole ticks every hop is the same; with the
  # feet further downhill, a shallower swing end and a slower velocity integral it locks onto
  # the schedule (touch-downs on the scheduled tick, the rear feet lift one tick early). Local
  # search on seeds 3000.. (10 x 20 s), then only the changes that mattered kept (one-at-a-time
  # reverts on seeds 3000.. and 1000..). 10 x 20 s match: 0.954 (seeds 1000.., the table's),
  # 0.959 (3000..), 0.949 (5000.., never used to choose); at 6 / 10 / 16 degrees 0.88 / 0.88 /
  # 0.93 (was 0.83 / 0.81 / 0.77). Those were at kp x0.85; at the description's gains (now
  # the rule) 0.942 on seeds 1000...
  overrides { robot: "stoch4" gait: "pronk" terrain: "slope" params {
    frequency: 4.16666667 slope_shift: 1.98 pitch_rate_gain: 0.005 foothold_gain: 0.091
    push: 0.066 lead: 0.026 swing_height: 0.093 touchdown_depth: 0.021
    velocity_integral_gain: 2.29 } }
  # Flat bound, at the description's gains (it was kp x1.5 until the gains the learned policy
  # runs at were made the rule; at those Go1 and Stoch 4 still pass, 10 x 20 s: vx 0.488 / 0.499,
  # match 0.900 / 0.897). Go1 needs more push to turn. Stoch 5 at its gains crawled (vx 0.227):
  # random search (2 x 8 s from seed 5000, confirm 6 x 12 s from 6000; held out 10 x 20 s from
  # 7000: flat vx 0.470 / match 0.919, lateral 0.299 / 0.923, yaw 0.474 / 0.922) found a slower,
  # higher-stepping bound with pitch-rate damping and the nose 3.4 degrees up.
  overrides { robot: "go1" gait: "bound" terrain: "flat" params { push: 0.06 } }
  # Go1 turns through its yaw integral, which a policy cannot observe: with the integral off, a
  # 0.5 rad/s command turned trot 0.22, pronk 0.24, pace 0.23 and bound -0.03 rad/s (10 x 20 s
  # from seed 1000). A feedforward of 2 (bound 4.5; a sweep of 4 x 12 s) turns 0.49 / 0.47 / 0.45
  # / 0.50 without it, so the integral is left only the residual: with it, 0.50 / 0.50 / 0.50 /
  # 0.51 (was 0.49 / 0.50 / 0.49 / 0.45; 10 x 20 s, 2026-12-25).
  overrides { robot: "go1" gait: "" params { yaw_feedforward: 2.0 } }
  overrides { robot: "go1" gait: "bound" params { yaw_feedforward: 4.5 } }
  overrides { robot: "stoch5" gait: "bound" terrain: "flat" params {
    frequency: 4.644 push: 0.04378 push_start: 0.248 swing_height: 0.1935 height: 0.8284
    pitch_offset: -0.06 pitch_rate_gain: 0.009705 foothold_gain: 0.05136 lead: 0.03038
    velocity_integral_gain: 2.728 } }
  # Uphill pace on the two Stoch robots (random search, 2 seeds x 8 s, confirmed on 5 x 12 s):
  # more downhill foot shift against the nose-up moment of the uphill ground force, roll-rate
  # damping, a lower swing.
  # (swing 0.119 -> 0.10 after the 10-seed table: Stoch 4 fell once in 10, match 0.79 -> 0.89.)
  # Stoch 4 then fell on low-friction ground (static friction under 0.55: 12 of 53 such seeds
  # within 4 s at 15 degrees; seeds 5005 and 9006 of the held-out blocks): a random search
  # (40 candidates, 40 seeds x 6 s from 6000; confirmed on 40 x 12 s from 7000: 35/40 -> 40/40,
  # match 0.84 -> 0.89) found a lower trunk (height 0.866) with the nose 0.9 degrees up; held out
  # 10 x 20 s on seeds 1000 / 5000 / 9000: 10/10 each (was 10 / 9 / 9), match 0.90 / 0.91 / 0.90.
  overrides { robot: "stoch4" gait: "pace" terrain: "slope" params {
    frequency: 5.26 slope_shift: 1.47 swing_height: 0.10 roll_rate_gain: 0.039 foothold_gain: 0.0689
    height: 0.866 pitch_offset: -0.0161 } }
  overrides { robot: "stoch5" gait: "pace" terrain: "slope" params {
    frequency: 5.26 slope_shift: 1.47 swing_height: 0.10 roll_rate_gain: 0.039 foothold_gain: 0.067 } }
  # Uphill bound (random search per robot: 2 seeds x 8 s from seed 5000 to screen, 6 x 12 s from
  # 6000 to confirm; held out: 10 x 20 s from 7000): softer joints (Go1 / Stoch 4 kp x 0.63 /
  # 0.43; Stoch 5 first x0.7, then searched again at x1, below: the stiff
  # stance pair bounced off at touch-down, its feet unloaded and slipped), feet shifted further
  # downhill (slope_shift 1.8-2.2) against the nose-up moment of the uphill push, a longer
  # late-stance push, the swing aimed in the measured pitch. Go1 is also searched on the
  # low-friction seeds (static friction 0.41-0.44: 8 of them in the confirm set), where it
  # nose-dived while sliding back; held out: 10 x 20 s from 9000 10/10, vx 0.490, match 0.939,
  # and 8 other seeds of friction 0.40-0.43 all up (vx 0.29-0.47, match 0.86-0.88).
  overrides { robot: "go1" gait: "bound" terrain: "slope" params {
    push: 0.1335 push_start: 0.6772 swing_pitch_compensation: 0.4544 kp_scale: 0.63
    slope_shift: 2.104 foothold_gain: 0.04 touchdown_depth: 0.04305 height: 0.75 frequency: 4.991
    swing_height: 0.1494 velocity_integral_gain: 6 pitch_offset: 0.073 } }
  # Stoch 4 searched again with gain-equivalent targets (below; at them the search above walked
  # up at 0.28 m/s): 4 seeds x 16 s from 5000, then 6 x 16 s from 6100 for the gait match; held
  # out 10 x 20 s: 7000 9/10 (vx 0.485, match 0.897; one low-friction slide), 9000 10/10 (vx 0.500,
  # match 0.913). Before (scaled gains, kp x0.4294): push 0.0865 push_start 0.4422
  # swing_pitch_compensation 1.0436 slope_shift 1.8 height 0.8322 foothold_gain 0.0591 lead 0.0283
  # swing_height 0.0848 frequency 5.5508 touchdown_depth 0.0348.
  overrides { robot: "stoch4" gait: "bound" terrain: "slope" params {
    push: 0.0669 push_start: 0.2791 swing_pitch_compensation: 0.9142 kp_scale: 0.5070
    slope_shift: 2.3605 height: 0.9016 foothold_gain: 0.0307 lead: 0.0249 swing_height: 0.0943
    frequency: 6.2520 touchdown_depth: 0.0303 velocity_integral_gain: 2.8256 } }
  # Stoch 5 searched again at its description's gains (held out 10 x 20 s from 7000: vx 0.503,
  # match 0.929; 4 seeds of friction 0.40-0.41 up at vx 0.51); Go1 and Stoch 4 did not get there
  # at theirs (best Go1 match 0.77, Stoch 4 7/8 survive, match 0.63), so they keep theirs softer.
  overrides { robot: "stoch5" gait: "bound" terrain: "slope" params {
    frequency: 4.1 push: 0.09163 swing_pitch_compensation: 0.763 slope_shift: 2.2
    swing_height: 0.08733 lead: 0.01747 velocity_integral_gain: 1.893 height: 0.9046
    touchdown_depth: 0.04974 foothold_gain: 0.07211 } }
  # Uphill trot: Stoch 4 fell in 4 of 10 seeds (Stoch 5 in 1) from a growing roll-pitch
  # oscillation; roll-rate damping on the stance legs and a lower swing (10 seeds x 20 s: all
  # three robots 10/10, match Go1 0.87, Stoch 4 0.90, Stoch 5 0.88).
  overrides { robot: "" gait: "trot" terrain: "slope" params { roll_rate_gain: 0.03 swing_height: 0.12 } }
)pb";

void MergeParams(const proto::ExpertGaitParams& from, proto::ExpertGaitParams* to) {
  to->MergeFrom(from);  // proto2 MergeFrom copies only the fields set in `from`
}

const proto::ExpertGaitParams& GaitSection(const proto::ExpertConfig& c, Gait g) {
  switch (g) {
    case Gait::kTrot: return c.trot();
    case Gait::kPronk: return c.pronk();
    case Gait::kBound: return c.bound();
    case Gait::kPace: return c.pace();
  }
  return c.trot();
}

double SmoothStep(double u) {
  u = std::clamp(u, 0.0, 1.0);
  return 0.5 * (1.0 - std::cos(M_PI * u));
}

}  // namespace

proto::ExpertConfig DefaultExpertConfig() {
  proto::ExpertConfig c;
  ParseTextProto(kDefaultConfig, "built-in expert config", &c);
  return c;
}

proto::ExpertGaitParams ResolveParams(const proto::ExpertConfig& config, const std::string& robot,
                                      Gait gait, double slope_deg) {
  proto::ExpertGaitParams p;
  MergeParams(config.defaults(), &p);
  MergeParams(GaitSection(config, gait), &p);
  const bool sloped = TerrainOf(slope_deg) != Terrain::kFlat;
  for (const auto& o : config.overrides()) {
    if (!o.robot().empty() && o.robot() != robot) continue;
    if (!o.gait().empty() && o.gait() != GaitName(gait)) continue;
    if (o.terrain() == "flat" && sloped) continue;
    if (o.terrain() == "slope" && !sloped) continue;
    MergeParams(o.params(), &p);
  }
  if (config.description_gains()) p.set_kp_scale(1.0);
  return p;
}

ExpertController::ExpertController(proto::ExpertConfig config) : config_(std::move(config)) {}

double ExpertController::Frequency(Gait gait) const {
  return ResolveParams(config_, robot_.name(), gait, slope_ * 180.0 / M_PI).frequency();
}

bool ExpertController::PdGains(JointArray* kp, JointArray* kd) const {
  // Gain-equivalent targets: the joints keep the description's gains; Act converts the targets.
  const double s = config_.gain_equivalent_targets() ? 1.0 : params_.kp_scale();
  for (int j = 0; j < kNumJoints; ++j) {
    (*kp)[j] = kp_[j] * s;
    (*kd)[j] = kd_[j] * std::sqrt(s);
  }
  return s != 1.0;
}

void ExpertController::Reset(const sim::EpisodeConfig& config, const sim::SensorReading& first) {
  robot_ = config.robot;
  slope_ = config.slope_deg * M_PI / 180.0;
  dt_ = config.options.control_dt;
  legs_ = kin::LegGeometries(robot_);
  leg_length_ = legs_[0].thigh + legs_[0].shank;
  const auto& p = robot_.profile();
  mass_ = p.base_mass() + kNumLegs * (p.abduction_mass() + p.thigh_mass() + p.shank_mass() +
                                      robot_.foot_mass());
  q_default_ = DefaultJointAngles(robot_);
  lower_ = JointLower(robot_);
  upper_ = JointUpper(robot_);
  kp_ = JointKp(robot_);
  kd_ = JointKd(robot_);
  // Nominal footholds: under the hips (plus the abduction offset), at the default posture's mean
  // depth.
  double depth = 0;
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const Eigen::Vector3d q(q_default_[3 * leg], q_default_[3 * leg + 1], q_default_[3 * leg + 2]);
    depth += -kin::LegForward(legs_[leg], q).z() / kNumLegs;
  }
  height_ = depth;
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const kin::LegGeometry& g = legs_[leg];
    nominal_[leg] = Eigen::Vector3d(g.hip.x(), g.hip.y() + g.side * g.abduction, g.hip.z() - height_);
    const Eigen::Vector3d q(first.q[3 * leg], first.q[3 * leg + 1], first.q[3 * leg + 2]);
    target_[leg] = kin::LegForward(g, q);
    liftoff_[leg] = target_[leg];
    in_stance_[leg] = true;
  }
  clock_ = GaitClock();
  gait_set_ = false;
  vel_integral_.setZero();
  yaw_integral_ = 0;
  time_ = 0;
  schedule_clock_ = 0;
}

void ExpertController::SelectGait(const eval::Command& command) {
  if (gait_set_ && command.gait == gait_) return;
  const bool change = gait_set_;
  gait_ = command.gait;
  params_ = ResolveParams(config_, robot_.name(), gait_, slope_ * 180.0 / M_PI);
  clock_.SetGait(command.theta, params_.frequency(), config_.duty());
  gait_set_ = true;
  // A gait whose cycle is a whole number of control ticks (pace: 10 at 5 Hz) has its stance
  // and swing boundaries on ticks when started from rest (the clock starts at 0). After a change
  // from another frequency the clock sits between grid points, every switch comes up to one tick
  // (a tenth of a pace cycle) late, and pace held a 0.75 contact match instead of 0.96 after
  // trot. Snap the clock to the grid at the change (a jump of at most half a tick).
  if (change) {
    const double ticks = 1.0 / (params_.frequency() * dt_);
    const double n = std::round(ticks);
    if (n >= 2 && std::abs(ticks - n) < 1e-6) {
      double g = std::round(clock_.value() * n) / n;
      if (g >= 1.0) g -= 1.0;
      clock_.Reset(g);
    }
  }
}

// What one tick's legs share: the commanded and measured motion, the desired frame and the
// measured attitude in it (all in the trunk frame unless named otherwise).
struct ExpertController::Tick {
  Eigen::Vector2d v_cmd, v_meas;  // (2) m/s, commanded (ramped in) and measured
  double wz_cmd = 0, wz_meas = 0;  // rad/s
  Eigen::Vector2d v_sweep;        // (2) m/s, stance sweep: feedforward x command + integral
  double w_sweep = 0;             // rad/s
  double h = 0;                   // m, trunk height above the feet
  Eigen::Vector2d shift;          // (2) m, nominal footholds moved downhill on a slope
  Eigen::Vector3d grf_total;      // (3) N, the weight the stance legs carry
  Eigen::Matrix3d terrain;        // world <- terrain-parallel frame
  Eigen::Matrix3d swing_rot;      // swing feet aim in the measured attitude
  Eigen::Matrix3d pitch_rot;      // desired trunk pitch (pitch_offset) from the terrain
  double t_stance = 0;            // s, stance duration at the clock's frequency
  std::array<LegPhase, kNumLegs> phases;
  int n_stance = 0;               // legs in stance this tick
};

ExpertController::Tick ExpertController::BeginTick(const sim::SensorReading& r,
                                                   const eval::Command& command) {
  const proto::ExpertGaitParams& P = params_;
  Tick f;
  f.t_stance = config_.duty() / clock_.frequency();

  // Commanded velocity, ramped in after a reset.
  const double ramp = config_.command_ramp_s() > 0 ? std::min(1.0, time_ / config_.command_ramp_s()) : 1.0;
  f.v_cmd = Eigen::Vector2d(ramp * command.velocity[0], ramp * command.velocity[1]);
  f.wz_cmd = ramp * command.velocity[2];
  f.v_meas = Eigen::Vector2d(r.base_lin_vel_body.x(), r.base_lin_vel_body.y());
  f.wz_meas = r.base_ang_vel_body.z();

  // Integral of the velocity error (privileged true velocity).
  const double lim = config_.integral_limit();
  vel_integral_ += P.velocity_integral_gain() * (f.v_cmd - f.v_meas) * dt_;
  vel_integral_ = vel_integral_.cwiseMax(-lim).cwiseMin(lim);
  yaw_integral_ += config_.yaw_integral_gain() * (f.wz_cmd - f.wz_meas) * dt_;
  yaw_integral_ = std::clamp(yaw_integral_, -2 * lim, 2 * lim);
  f.v_sweep = P.velocity_feedforward() * f.v_cmd + vel_integral_;
  f.w_sweep = P.yaw_feedforward() * f.wz_cmd + yaw_integral_;

  // Desired frame: parallel to the terrain, heading = measured yaw. Downhill direction and the
  // weight each stance leg carries, in that frame.
  const double yaw = r.rpy.z();
  const Eigen::Vector2d uphill(std::cos(yaw), -std::sin(yaw));  // world +x in the trunk frame
  f.h = height_ * P.height();
  f.shift = -P.slope_shift() * f.h * std::tan(slope_) * uphill;
  f.grf_total =
      mass_ * kGravity *
      Eigen::Vector3d(std::sin(slope_) * uphill.x(), std::sin(slope_) * uphill.y(), std::cos(slope_));

  // Measured trunk attitude relative to the desired frame (terrain-parallel, same heading).
  f.terrain = Eigen::AngleAxisd(-slope_, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const Eigen::Matrix3d in_terrain = f.terrain.transpose() * r.base_quat.toRotationMatrix();
  const double heading = std::atan2(in_terrain(1, 0), in_terrain(0, 0));
  const Eigen::Matrix3d tilt =
      Eigen::AngleAxisd(-heading, Eigen::Vector3d::UnitZ()).toRotationMatrix() * in_terrain;
  const double tilt_pitch = std::asin(std::clamp(-tilt(2, 0), -1.0, 1.0));
  const double tilt_roll = std::atan2(tilt(2, 1), tilt(2, 2));
  f.swing_rot =
      (Eigen::AngleAxisd(P.swing_pitch_compensation() * tilt_pitch, Eigen::Vector3d::UnitY()) *
       Eigen::AngleAxisd(P.swing_roll_compensation() * tilt_roll, Eigen::Vector3d::UnitX()))
          .toRotationMatrix();

  f.phases = clock_.Legs(P.lead());
  for (const auto& ph : f.phases) f.n_stance += ph.stance;
  f.pitch_rot = Eigen::AngleAxisd(P.pitch_offset(), Eigen::Vector3d::UnitY()).toRotationMatrix();
  return f;
}

void ExpertController::StanceFoot(int leg, const Eigen::Vector3d& nom, const Tick& f,
                                  const Eigen::Vector3d& w) {
  const proto::ExpertGaitParams& P = params_;
  const LegPhase& ph = f.phases[leg];
  Eigen::Vector3d& p = target_[leg];
  if (!in_stance_[leg]) in_stance_[leg] = true;  // touch-down: continue from the swing end
  // Sweep backward with the body's commanded motion.
  const Eigen::Vector2d xy = p.head<2>();
  const Eigen::Vector2d rot(-f.w_sweep * xy.y(), f.w_sweep * xy.x());
  p.head<2>() -= (f.v_sweep + rot) * dt_;
  // Height: nominal + attitude rate damping + late-stance push.
  double z = nom.z();
  z += P.roll_rate_gain() * w.x() * nom.y() - P.pitch_rate_gain() * w.y() * nom.x();
  if (P.push() > 0 && ph.progress > P.push_start()) {
    const double u = (ph.progress - P.push_start()) / (1.0 - P.push_start());
    z -= P.push() * leg_length_ * u * u;
  }
  p.z() = z;
}

void ExpertController::SwingFoot(int leg, const Eigen::Vector3d& nom, const Tick& f) {
  const proto::ExpertGaitParams& P = params_;
  const double L = leg_length_;
  const LegPhase& ph = f.phases[leg];
  Eigen::Vector3d& p = target_[leg];
  if (in_stance_[leg]) {
    in_stance_[leg] = false;
    liftoff_[leg] = p;
  }
  // Raibert foothold for the coming stance.
  const double foothold_limit = config_.foothold_limit() * L;
  Eigen::Vector2d corr((f.v_meas.x() - f.v_cmd.x()) * P.foothold_gain(),
                       (f.v_meas.y() - f.v_cmd.y()) * P.lateral_foothold_gain());
  corr = corr.cwiseMax(-foothold_limit).cwiseMin(foothold_limit);
  const Eigen::Vector2d n_xy = nom.head<2>();
  const Eigen::Vector2d yaw_step(-f.wz_cmd * n_xy.y(), f.wz_cmd * n_xy.x());
  const Eigen::Vector2d land = n_xy + (f.v_cmd + yaw_step) * (0.5 * f.t_stance) + corr;
  const double b = SmoothStep(ph.progress);
  p.head<2>() = liftoff_[leg].head<2>() + (land - liftoff_[leg].head<2>()) * b;
  const double z_land = nom.z() - P.touchdown_depth() * L;
  p.z() = liftoff_[leg].z() + (z_land - liftoff_[leg].z()) * b +
          P.swing_height() * L * std::sin(M_PI * ph.progress);
}

Eigen::Vector3d ExpertController::LegJoints(int leg, const Tick& f) const {
  const proto::ExpertGaitParams& P = params_;
  const LegPhase& ph = f.phases[leg];
  const Eigen::Vector3d& p = target_[leg];
  // Swing feet aim in the measured attitude (faded in over the first 30 % of the swing).
  Eigen::Vector3d p_plan = p;
  if (!ph.stance) {
    const double k = SmoothStep(ph.progress / 0.3);
    p_plan = p + k * (f.swing_rot.transpose() * p - p);
  }
  // Inverse kinematics (in the trunk frame of the desired attitude: pitched by pitch_offset
  // from the terrain) and the weight feed-forward.
  const kin::IkResult ik = kin::LegInverse(legs_[leg], f.pitch_rot.transpose() * p_plan);
  Eigen::Vector3d q = ik.q;
  if (ph.stance && config_.weight_feedforward() && f.n_stance > 0) {
    // Fade the load in and out over the first and last 10 % of the stance.
    const double fade = std::clamp(std::min(ph.progress, 1.0 - ph.progress) / 0.1, 0.0, 1.0);
    const Eigen::Vector3d force = f.pitch_rot.transpose() * f.grf_total * (fade / f.n_stance);
    const Eigen::Vector3d tau = -kin::LegJacobian(legs_[leg], q).transpose() * force;
    for (int k = 0; k < 3; ++k) q[k] += tau[k] / (kp_[3 * leg + k] * P.kp_scale());
  }
  return q;
}

void ExpertController::Trace(const sim::SensorReading& r, const Tick& f) const {
  std::fprintf(stderr, "t %.2f g %.17g h %.3f rp %+.3f %+.3f v %+.2f %+.2f w %+.2f |", time_,
               clock_.value(), r.base_height, r.rpy.x(), r.rpy.y(), f.v_meas.x(), f.v_meas.y(),
               f.wz_meas);
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const Eigen::Vector3d q(r.q[3 * leg], r.q[3 * leg + 1], r.q[3 * leg + 2]);
    const Eigen::Vector3d act = kin::LegForward(legs_[leg], q);
    std::fprintf(stderr, " %c%c z %+.3f/%+.3f x %+.3f/%+.3f", f.phases[leg].stance ? 'S' : 's',
                 r.foot_contact[leg] ? 'C' : '.', target_[leg].z(), act.z(), target_[leg].x(),
                 act.x());
  }
  if (std::getenv("MORPHD_EXPERT_TRACE_FORCE")) {
    // Ground force on each foot in the terrain frame (x uphill, z normal), N.
    std::fprintf(stderr, " | F");
    for (int leg = 0; leg < kNumLegs; ++leg) {
      const Eigen::Vector3d force = f.terrain.transpose() * r.foot_force_world[leg];
      std::fprintf(stderr, " %+6.1f %+6.1f", force.x(), force.z());
    }
  }
  std::fprintf(stderr, "\n");
}

obs::Action ExpertController::Act(const sim::SensorReading& r, const obs::PolicyInput&,
                                   const eval::Command& command) {
  SelectGait(command);
  const Tick f = BeginTick(r, command);
  JointArray q_target = q_default_;
  for (int leg = 0; leg < kNumLegs; ++leg) {
    // The leg's nominal foothold this tick: stance width, trunk height, downhill shift.
    Eigen::Vector3d nom = nominal_[leg];
    nom.y() *= params_.stance_width();
    nom.z() = legs_[leg].hip.z() - f.h;
    nom.head<2>() += f.shift;
    if (f.phases[leg].stance)
      StanceFoot(leg, nom, f, r.base_ang_vel_body);
    else
      SwingFoot(leg, nom, f);
    const Eigen::Vector3d q = LegJoints(leg, f);
    for (int k = 0; k < 3; ++k) {
      const int j = 3 * leg + k;
      q_target[j] = std::clamp(q[k], lower_[j], upper_[j]);
    }
  }
  const double s = params_.kp_scale();
  if (config_.gain_equivalent_targets() && s != 1.0) {
    // The same PD torque at this tick's state from the description's gains (proto/expert.proto).
    const double damping = 1.0 - std::sqrt(s);
    for (int j = 0; j < kNumJoints; ++j) {
      const double q = r.q[j] + s * (q_target[j] - r.q[j]) + damping * kd_[j] / kp_[j] * r.qd[j];
      q_target[j] = std::clamp(q, lower_[j], upper_[j]);
    }
  }
  if (std::getenv("MORPHD_EXPERT_TRACE")) Trace(r, f);
  schedule_clock_ = clock_.value();
  clock_.Advance(dt_);
  time_ += dt_;
  obs::Action a{};
  for (int j = 0; j < kNumJoints; ++j) a[j] = static_cast<float>(q_target[j] - q_default_[j]);
  return a;
}

}  // namespace morphd::experts
