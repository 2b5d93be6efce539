#include "sim/world/world.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <stdexcept>

#include "proto/textproto.h"
#include "sim/world/robot_system.h"

#ifndef MORPHD_SOURCE_DIR
#define MORPHD_SOURCE_DIR "."
#endif

namespace morphd::sim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// SplitMix64: small, seeded, identical on every platform (std distributions are not).
uint64_t NextU64(uint64_t& s) {
  uint64_t z = (s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}
double Uniform(uint64_t& s, double lo, double hi) {
  const double u = static_cast<double>(NextU64(s) >> 11) * (1.0 / 9007199254740992.0);
  return lo + (hi - lo) * u;
}


void CheckOptions(const SimOptions& o) {
  auto bad = [](const std::string& what) { throw std::invalid_argument("SimOptions." + what); };
  if (!(o.physics_dt > 1e-6 && o.physics_dt <= 0.005)) bad("physics_dt must be in (1e-6, 5e-3] s");
  if (!(o.control_dt >= o.physics_dt && o.control_dt <= 1.0)) bad("control_dt must be in [physics_dt, 1] s");
  const double n = o.control_dt / o.physics_dt;
  if (std::abs(n - std::round(n)) > 1e-6) bad("control_dt must be a multiple of physics_dt");
  if (!(o.max_dissipation > 0 && o.max_dissipation <= 100)) bad("max_dissipation must be in (0, 100] s/m");
  if (!(o.stick_length > 0 && o.stick_length < 0.1)) bad("stick_length must be in (0, 0.1) m");
  if (!(o.stick_damping_speed > 0)) bad("stick_damping_speed must be > 0 m/s");
  if (!(o.fall_tilt > 0)) bad("fall_tilt must be > 0 rad");
  if (!(o.drop_height >= 0 && o.drop_height < 5)) bad("drop_height must be in [0, 5) m");
}

void CheckRandomization(const DomainRandomization& d, const proto::RobotDescription& r) {
  auto bad = [](const std::string& what) {
    throw std::invalid_argument("DomainRandomization." + what);
  };
  if (!(d.ground_friction >= 0 && d.ground_friction <= 5)) bad("ground_friction must be in [0, 5]");
  if (!(d.joint_friction >= 0 && d.joint_friction <= 100)) bad("joint_friction must be in [0, 100] N m");
  if (!(d.restitution >= 0 && d.restitution < 1)) bad("restitution must be in [0, 1)");
  if (!(d.added_base_mass > -0.5 * r.profile().base_mass() && d.added_base_mass < 10 * r.profile().base_mass()))
    bad("added_base_mass must be in (-base_mass / 2, 10 base_mass) kg");
  if (!d.com_offset.allFinite() || d.com_offset.norm() > 0.5) bad("com_offset must be finite and < 0.5 m");
  if (!(d.push_magnitude >= 0 && d.push_duration >= 0 && d.push_interval >= 0 &&
        std::isfinite(d.push_magnitude + d.push_duration + d.push_interval)))
    bad("push_magnitude, push_duration and push_interval must be >= 0");
}

}  // namespace

double RestitutionOfDissipation(double c, double v) {
  // m x'' = -x^1.5 (1 + 1.5 c x'), x(0) = 0, x'(0) = v (m = k = 1: e depends on c v only).
  double x = 0, xd = v;
  const double dt = 1e-3 * std::min(1.0, 1.0 / std::max(v, 1e-3));
  auto acc = [c](double x, double xd) {
    if (x <= 0) return 0.0;
    return -std::max(0.0, std::pow(x, 1.5) * (1.0 + 1.5 * c * xd));
  };
  for (int i = 0; i < 2000000; ++i) {
    // RK4
    const double k1x = xd, k1v = acc(x, xd);
    const double k2x = xd + 0.5 * dt * k1v, k2v = acc(x + 0.5 * dt * k1x, xd + 0.5 * dt * k1v);
    const double k3x = xd + 0.5 * dt * k2v, k3v = acc(x + 0.5 * dt * k2x, xd + 0.5 * dt * k2v);
    const double k4x = xd + dt * k3v, k4v = acc(x + dt * k3x, xd + dt * k3v);
    x += dt / 6 * (k1x + 2 * k2x + 2 * k3x + k4x);
    xd += dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v);
    if (x <= 0) return std::max(0.0, -xd) / v;           // left the surface
    if (xd < 0 && acc(x, xd) == 0.0) return -xd / v;     // separated inside (force zero)
  }
  return 0.0;
}

double DissipationForRestitution(double e, double c_max) {
  if (RestitutionOfDissipation(c_max, 1.0) >= e) return c_max;
  double lo = 0, hi = c_max;  // e(lo) > e >= ... e(hi) < e
  for (int i = 0; i < 40; ++i) {
    const double mid = 0.5 * (lo + hi);
    (RestitutionOfDissipation(mid, 1.0) > e ? lo : hi) = mid;
  }
  return 0.5 * (lo + hi);
}

DomainRandomization DrawRandomization(const RandomizationRanges& r,
                                      const proto::RobotDescription& robot, uint64_t seed) {
  uint64_t s = seed ^ 0xD1B54A32D192ED03ull;
  DomainRandomization d;
  const auto& p = robot.profile();
  d.ground_friction = Uniform(s, r.ground_friction_min, r.ground_friction_max);
  d.joint_friction = Uniform(s, r.joint_friction_min, r.joint_friction_max);
  d.restitution = Uniform(s, r.restitution_min, r.restitution_max);
  d.added_base_mass = p.base_mass() * Uniform(s, r.added_mass_min, r.added_mass_max);
  d.com_offset = Eigen::Vector3d(
      p.body_length() * Uniform(s, -r.com_offset_max_x, r.com_offset_max_x),
      p.body_width() * Uniform(s, -r.com_offset_max_y, r.com_offset_max_y),
      Uniform(s, -r.com_offset_max_z, r.com_offset_max_z));
  const double total = p.base_mass() + d.added_base_mass +
                       kNumLegs * (p.abduction_mass() + p.thigh_mass() + p.shank_mass() +
                                   robot.foot_mass());
  const bool push = Uniform(s, 0, 1) < r.push_probability;
  const double mag = total * r.push_max_accel * Uniform(s, 0.2, 1.0);
  const double dur = Uniform(s, r.push_duration_min, r.push_duration_max);
  const double interval = Uniform(s, r.push_interval_min, r.push_interval_max);
  if (push) {
    d.push_magnitude = mag;
    d.push_duration = dur;
    d.push_interval = interval;
  }
  return d;
}

std::vector<std::string> RobotNames() { return {"go1", "stoch4", "stoch5"}; }

proto::RobotDescription LoadRobot(const std::string& name) {
  namespace fs = std::filesystem;
  for (char ch : name)
    if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '_' || ch == '-'))
      throw ConfigError("robot name '" + name + "' may hold only letters, digits, '_' and '-'");
  std::vector<fs::path> dirs;
  if (const char* env = std::getenv("MORPHD_ROBOTS_DIR")) dirs.emplace_back(env);
  dirs.emplace_back("sim/robots");
  dirs.emplace_back(fs::path(MORPHD_SOURCE_DIR) / "sim" / "robots");
  std::string tried;
  for (const auto& d : dirs) {
    const fs::path f = d / (name + ".txtpb");
    std::error_code ec;
    if (fs::is_regular_file(f, ec)) return LoadRobotDescription(f.string());
    tried += (tried.empty() ? "" : ", ") + f.string();
  }
  throw ConfigError("robot '" + name + "' not found (looked for " + tried + ")");
}

World::World(const EpisodeConfig& config) { Reset(config); }
World::~World() = default;

SensorReading World::Reset(const EpisodeConfig& config) {
  if (auto e = ValidateRobotDescription(config.robot); !e.empty())
    throw std::invalid_argument("robot description: " + e);
  CheckOptions(config.options);
  if (!(std::abs(config.slope_deg) <= 45.0))
    throw std::invalid_argument("slope_deg must be in [-45, 45] degrees");
  config_ = config;
  dr_ = config.randomize ? DrawRandomization(config.ranges, config.robot, config.seed)
                         : config.fixed;
  CheckRandomization(dr_, config.robot);
  const double s = config.slope_deg * kPi / 180.0;
  normal_ = Eigen::Vector3d(-std::sin(s), 0.0, std::cos(s));
  q_default_ = DefaultJointAngles(config.robot);
  lower_ = JointLower(config.robot);
  upper_ = JointUpper(config.robot);
  JointActuation act;
  act.kp = JointKp(config.robot);
  act.kd = JointKd(config.robot);
  act.effort = JointEffort(config.robot);
  act.velocity = JointVelocity(config.robot);
  act.lower = lower_;
  act.upper = upper_;
  act.friction = dr_.joint_friction;
  const double c = DissipationForRestitution(dr_.restitution, config.options.max_dissipation);
  sys_ = std::make_unique<RobotSystem>(config.robot, dr_, config.options, act, normal_, c);
  velocity_.emplace(config.robot);
  rng_state_ = config.seed ^ 0x5851F42D4C957F2Dull;
  pushes_.clear();
  next_push_ = dr_.push_interval;
  push_end_ = 0;
  physics_steps_ = 0;
  trunk_touched_ = false;
  knee_touched_ = -1;
  reading_ = SensorReading();
  PlaceAtDefault();
  sys_->SetTargets(q_default_);
  FillReading();
  return reading_;
}

void World::PlaceAtDefault() {
  const double s = config_.slope_deg * kPi / 180.0;
  // Trunk parallel to the terrain (pitched nose-up by the slope), joints at the default.
  const Eigen::Matrix3d R = Eigen::AngleAxisd(-s, Eigen::Vector3d::UnitY()).toRotationMatrix();
  sys_->Place(R, Eigen::Vector3d::Zero(), q_default_);
  // Lowest foot surface along the normal, then lift the trunk so that it touches.
  const auto centres = sys_->SphereCentres();
  double lowest = 1e9;
  for (size_t i = 0; i < centres.size(); ++i) {
    const auto& sp = sys_->spheres()[i];
    if (sp.kind == ContactSphere::kFoot) lowest = std::min(lowest, normal_.dot(centres[i]) - sp.radius);
  }
  sys_->Place(R, (-lowest + config_.options.drop_height) * normal_, q_default_);
}

void World::SetPdGains(const JointArray& kp, const JointArray& kd) {
  for (int j = 0; j < kNumJoints; ++j)
    if (!(kp[j] >= 0 && kd[j] >= 0 && std::isfinite(kp[j]) && std::isfinite(kd[j])))
      throw std::invalid_argument("SetPdGains: gains must be finite and >= 0 (joint " +
                                  std::to_string(j) + ")");
  sys_->SetGains(kp, kd);
}

SensorReading World::Step(const obs::Action& action) {
  JointArray target;
  for (int j = 0; j < kNumJoints; ++j) {
    if (!std::isfinite(action[j]))
      throw std::invalid_argument("World::Step: action[" + std::to_string(j) + "] is not finite");
    target[j] = q_default_[j] + action[j];
  }
  return StepAbsolute(target);
}

SensorReading World::StepAbsolute(const JointArray& q_target) {
  JointArray t;
  for (int j = 0; j < kNumJoints; ++j) {
    if (!std::isfinite(q_target[j]))
      throw std::invalid_argument("World::StepAbsolute: target[" + std::to_string(j) +
                                  "] is not finite");
    t[j] = std::clamp(q_target[j], lower_[j], upper_[j]);
  }
  sys_->SetTargets(t);
  trunk_touched_ = false;
  knee_touched_ = -1;
  const int n = static_cast<int>(std::lround(control_dt() / physics_dt()));
  for (int i = 0; i < n; ++i) {
    UpdatePush();
    PhysicsStep();
  }
  FillReading();
  return reading_;
}

void World::UpdatePush() {
  if (dr_.push_interval <= 0 || dr_.push_magnitude <= 0 || dr_.push_duration <= 0) return;
  const double t = physics_steps_ * physics_dt();
  if (t >= next_push_ - 1e-12) {
    const double a = Uniform(rng_state_, -kPi, kPi);
    const Eigen::Vector3d f(dr_.push_magnitude * std::cos(a), dr_.push_magnitude * std::sin(a), 0);
    pushes_.push_back({t, f});
    sys_->SetPush(f);
    push_end_ = t + dr_.push_duration;
    next_push_ += dr_.push_interval;
  } else if (push_end_ > 0 && t >= push_end_ - 1e-12) {
    sys_->SetPush(Eigen::Vector3d::Zero());
    push_end_ = 0;
  }
}

void World::PhysicsStep() {
  const unsigned touched = sys_->Step(physics_dt());
  if (touched & 1u) trunk_touched_ = true;
  for (int leg = 0; leg < kNumLegs; ++leg)
    if ((touched & (2u << leg)) && knee_touched_ < 0) knee_touched_ = leg;
  ++physics_steps_;
}

void World::FillReading() {
  const BaseState b = sys_->Read();
  SensorReading& r = reading_;
  r.time = b.time;
  const Eigen::Matrix3d& R = b.R;
  r.base_pos_world = b.p;
  r.base_quat = Eigen::Quaterniond(R).normalized();
  r.base_lin_vel_world = b.v;
  r.base_lin_vel_body = R.transpose() * b.v;
  r.base_ang_vel_body = R.transpose() * b.w;
  r.rpy = Eigen::Vector3d(std::atan2(R(2, 1), R(2, 2)), -std::asin(std::clamp(R(2, 0), -1.0, 1.0)),
                          std::atan2(R(1, 0), R(0, 0)));
  r.base_height = normal_.dot(r.base_pos_world);
  r.q = b.q;
  r.qd = b.qd;
  r.tau = sys_->MotorTorque();
  const auto contacts = sys_->Contacts();
  const auto& spheres = sys_->spheres();
  std::array<double, kNumLegs> foot_load{};
  for (size_t i = 0; i < spheres.size(); ++i) {
    if (spheres[i].kind != ContactSphere::kFoot) continue;
    const int leg = spheres[i].leg;
    r.foot_contact[leg] = contacts[i].active && contacts[i].normal_force > 0;
    r.foot_force_world[leg] = contacts[i].force;
    r.foot_pos_world[leg] = contacts[i].centre;
    // What a foot-force sensor reports (and the sim bridge relays to the daemons): |F|, N.
    foot_load[leg] = contacts[i].force.norm();
  }
  // The observation step, by the functions the robot daemon uses (proto/observation.h and the
  // velocity estimate of proto/leg_kinematics.h, on the gyro and the feet's loads).
  obs::Measurement m;
  m.quaternion = {r.base_quat.w(), r.base_quat.x(), r.base_quat.y(), r.base_quat.z()};
  m.gyro = {r.base_ang_vel_body.x(), r.base_ang_vel_body.y(), r.base_ang_vel_body.z()};
  m.q = r.q;
  m.dq = r.qd;
  const Eigen::Vector3d& v = velocity_->Update(r.q, r.qd, r.base_ang_vel_body, foot_load);
  m.lin_vel = {v.x(), v.y(), v.z()};
  r.step = obs::MeasureStep(m, q_default_);
  // Fall detection (sticky for the episode: the first reason stays).
  if (!r.fallen) {
    const double tilt = std::acos(std::clamp(normal_.dot(R.col(2)), -1.0, 1.0));
    const double standing = config_.robot.has_standing_height() ? config_.robot.standing_height()
                                                                 : 0.3;
    if (trunk_touched_) {
      r.fallen = true;
      r.fall_reason = "trunk contact";
    } else if (knee_touched_ >= 0) {
      r.fallen = true;
      r.fall_reason = "knee contact " + std::string(kLegNames[knee_touched_]);
    } else if (tilt > config_.options.fall_tilt) {
      r.fallen = true;
      r.fall_reason = "tilt " + std::to_string(tilt) + " rad";
    } else if (r.base_height < config_.options.fall_height_fraction * standing) {
      r.fallen = true;
      r.fall_reason = "height " + std::to_string(r.base_height) + " m";
    }
  }
}

double World::KineticEnergy() const { return sys_->KineticEnergy(); }
double World::TotalEnergy() const { return sys_->TotalEnergy(); }

std::array<LegPoints, 4> World::Legs() const {
  std::array<LegPoints, 4> out;
  for (int leg = 0; leg < kNumLegs; ++leg) out[leg].p = sys_->LegPoints(leg);
  return out;
}

std::array<Eigen::Vector3d, 8> World::TrunkCorners() const {
  const BaseState b = sys_->Read();
  const auto& ts = config_.robot.trunk_size();
  std::array<Eigen::Vector3d, 8> out;
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d c((i & 1 ? 0.5 : -0.5) * ts.x(), (i & 2 ? 0.5 : -0.5) * ts.y(),
                            (i & 4 ? 0.5 : -0.5) * ts.z());
    out[i] = b.p + b.R * c;
  }
  return out;
}

}  // namespace morphd::sim
