// Built as C++17 (Simbody 3.7's headers do not compile as C++20); see params.h.
#include "sim/world/robot_system.h"

#include <Simbody.h>

#include <algorithm>
#include <cmath>

namespace morphd::sim {
namespace {

using SimTK::Inertia;
using SimTK::MassProperties;
using SimTK::Rotation;
using SimTK::SpatialVec;
using SimTK::Transform;
using SimTK::Vec3;

// Speed-torque curve of the motors: full torque up to this fraction of the velocity limit,
// then falling linearly to zero at the limit (only when the torque drives the motion).
constexpr double kFullTorqueSpeedFraction = 0.6;
// Joint friction regularisation speed (rad/s): tanh(qd / this). Keeps friction / speed, the
// effective damping, small enough for the explicit step (see README).
constexpr double kJointFrictionSpeed = 0.25;
// Joint limit stops: stiffness and damping as multiples of the joint's PD gains.
constexpr double kLimitStiffnessFactor = 50.0;
constexpr double kLimitDampingFactor = 4.0;
// Trunk corner spheres (m).
constexpr double kCornerRadius = 0.01;

double Clamp(double v, double lo, double hi) { return std::min(hi, std::max(lo, v)); }
Vec3 ToVec3(const Eigen::Vector3d& v) { return Vec3(v.x(), v.y(), v.z()); }
Eigen::Vector3d ToEigen(const Vec3& v) { return {v[0], v[1], v[2]}; }

// Central inertia of a rod along z of `length` and radius `r` with mass `m`.
Inertia RodInertia(double m, double length, double r) {
  const double t = m * (length * length / 12.0 + r * r / 4.0);
  return Inertia(t, t, 0.5 * m * r * r);
}

// Mass properties about the body origin from parts given by mass, centre and central inertia.
struct Part {
  double m;
  Vec3 com;
  Inertia central;
};
MassProperties Combine(const std::vector<Part>& parts) {
  double m = 0;
  Vec3 c(0);
  for (const auto& p : parts) {
    m += p.m;
    c += p.m * p.com;
  }
  c /= m;
  Inertia about_origin(0);
  for (const auto& p : parts) about_origin += p.central.shiftFromMassCenter(-p.com, p.m);
  return MassProperties(m, c, about_origin);
}

// Per-contact state kept between physics steps (the stick anchor) and the last evaluation.
struct ContactState {
  bool active = false, sliding = false;
  double depth = 0, normal_force = 0, stick_energy = 0;
  Vec3 centre{0}, point{0}, force{0}, slip_dir{0};
  bool anchor_valid = false;
  Vec3 anchor{0};  // m, world, where the stick spring is tied to the terrain
};

}  // namespace

struct RobotSystem::Impl {
  proto::RobotDescription robot;
  double la = 0, lt = 0, ls = 0, trunk_mass = 0, total_mass = 0;
  Vec3 trunk_com{0};
  SimTK::MultibodySystem system;
  SimTK::SimbodyMatterSubsystem matter{system};
  SimTK::GeneralForceSubsystem forces{system};
  SimTK::MobilizedBody::Free trunk;
  std::array<SimTK::MobilizedBody::Pin, kNumJoints> joints;
  std::vector<ContactSphere> spheres;
  class Force;
  Force* force = nullptr;  // owned by `forces`
  SimTK::State state;
  SimTK::Vector udot, qdot;

  const SimTK::MobilizedBody& Body(int i) const {
    if (i == 0) return trunk;
    return joints[i - 1];
  }
};

// Everything but gravity, evaluated once per physics step (see robot_system.h).
class RobotSystem::Impl::Force : public SimTK::Force::Custom::Implementation {
 public:
  Force(const Impl* owner, const JointActuation& act, Vec3 normal, double mu_static,
        double dissipation, const SimOptions& opt, double damping_cap)
      : act(act), owner_(owner), n_(normal), mu_s_(mu_static),
        mu_d_(mu_static * kDynamicFrictionRatio), c_(dissipation),
        stick_length_(opt.stick_length), stick_speed_(opt.stick_damping_speed),
        damping_cap_(damping_cap), contacts_(owner->spheres.size()) {}

  void calcForce(const SimTK::State& s, SimTK::Vector_<SpatialVec>& body_forces,
                 SimTK::Vector_<Vec3>&, SimTK::Vector& mobility_forces) const override {
    // Joints: PD with limits, friction, limit stops.
    for (int j = 0; j < kNumJoints; ++j) {
      const auto& pin = owner_->joints[j];
      const double q = pin.getOneQ(s, 0), qd = pin.getOneU(s, 0);
      double tau = act.kp[j] * (target[j] - q) - act.kd[j] * qd;
      double lim = act.effort[j];
      if (tau * qd > 0) {  // driving the motion: the speed-torque curve applies
        const double a = std::abs(qd) / act.velocity[j];
        if (a > kFullTorqueSpeedFraction)
          lim *= Clamp((1.0 - a) / (1.0 - kFullTorqueSpeedFraction), 0.0, 1.0);
      }
      tau = Clamp(tau, -lim, lim);
      motor_tau_[j] = tau;
      double total = tau - act.friction * std::tanh(qd / kJointFrictionSpeed);
      if (q > act.upper[j])
        total -= kLimitStiffnessFactor * act.kp[j] * (q - act.upper[j]) +
                 kLimitDampingFactor * act.kd[j] * std::max(qd, 0.0);
      else if (q < act.lower[j])
        total -= kLimitStiffnessFactor * act.kp[j] * (q - act.lower[j]) +
                 kLimitDampingFactor * act.kd[j] * std::min(qd, 0.0);
      pin.applyOneMobilityForce(s, 0, total, mobility_forces);
    }
    // Contacts: Hunt-Crossley normal force; friction with a stick spring tied at the anchor.
    const auto& spheres = owner_->spheres;
    for (size_t i = 0; i < spheres.size(); ++i) {
      const ContactSphere& sp = spheres[i];
      ContactState& cs = contacts_[i];
      const auto& mb = owner_->Body(sp.body);
      const Transform& X_GB = mb.getBodyTransform(s);
      cs.centre = X_GB * ToVec3(sp.station);
      cs.depth = sp.radius - SimTK::dot(n_, cs.centre);
      if (cs.depth <= 0) {
        cs.active = cs.sliding = false;
        cs.depth = cs.normal_force = cs.stick_energy = 0;
        cs.force = Vec3(0);
        continue;
      }
      cs.active = true;
      cs.point = cs.centre - (sp.radius - cs.depth) * n_;  // on the terrain plane
      const Vec3 station = ~X_GB * cs.point;
      const Vec3 v = mb.findStationVelocityInGround(s, station);
      const double vn = SimTK::dot(v, n_);
      const Vec3 vt = v - vn * n_;
      // Hunt-Crossley: fe (1 + 1.5 c rate), its damping 1.5 c fe capped for the explicit step.
      const double fe = sp.hertz * std::pow(cs.depth, 1.5);
      const double fn = std::max(0.0, fe - std::min(1.5 * c_ * fe, damping_cap_) * vn);
      cs.normal_force = fn;
      const double kt = fn / stick_length_;
      const double bt = std::min(fn / stick_speed_, damping_cap_);
      Vec3 d(0);
      if (cs.anchor_valid) {
        d = cs.point - cs.anchor;
        d -= SimTK::dot(d, n_) * n_;
      }
      Vec3 ft = -kt * d - bt * vt;
      const double ft_norm = ft.norm();
      cs.sliding = ft_norm > mu_s_ * fn && ft_norm > 0;
      if (cs.sliding) {
        cs.slip_dir = ft / ft_norm;
        ft = mu_d_ * fn * cs.slip_dir;
      }
      cs.stick_energy = 0.5 * kt * d.normSqr();
      cs.force = fn * n_ + ft;
      mb.applyForceToBodyPoint(s, station, cs.force, body_forces);
    }
    if (push.normSqr() > 0)
      owner_->trunk.applyForceToBodyPoint(s, owner_->trunk_com, push, body_forces);
  }

  SimTK::Real calcPotentialEnergy(const SimTK::State& s) const override {
    double pe = 0;
    for (int j = 0; j < kNumJoints; ++j) {
      const double q = owner_->joints[j].getOneQ(s, 0);
      // PD spring with its torque clamp.
      const double e = std::abs(target[j] - q), kp = act.kp[j], f = act.effort[j];
      if (kp > 0) pe += (kp * e <= f) ? 0.5 * kp * e * e : f * e - 0.5 * f * f / kp;
      const double kl = kLimitStiffnessFactor * kp;
      if (q > act.upper[j]) pe += 0.5 * kl * (q - act.upper[j]) * (q - act.upper[j]);
      if (q < act.lower[j]) pe += 0.5 * kl * (q - act.lower[j]) * (q - act.lower[j]);
    }
    const auto& spheres = owner_->spheres;
    for (size_t i = 0; i < spheres.size(); ++i) {
      const ContactSphere& sp = spheres[i];
      const Vec3 centre = owner_->Body(sp.body).getBodyTransform(s) * ToVec3(sp.station);
      const double depth = sp.radius - SimTK::dot(n_, centre);
      if (depth > 0) pe += 0.4 * sp.hertz * std::pow(depth, 2.5) + contacts_[i].stick_energy;
    }
    return pe;
  }

  void UpdateAnchors() {
    for (auto& cs : contacts_) {
      if (!cs.active) {
        cs.anchor_valid = false;
      } else if (!cs.anchor_valid) {
        cs.anchor = cs.point;
        cs.anchor_valid = true;
      } else if (cs.sliding) {
        // Spring alone at the dynamic cone: -kt (p - a) = mu_d fn dir, kt = fn / stick_length.
        cs.anchor = cs.point + mu_d_ * stick_length_ * cs.slip_dir;
      }
    }
  }
  void FreeAnchors() {
    for (auto& cs : contacts_) cs.anchor_valid = false;
  }
  const std::vector<ContactState>& contacts() const { return contacts_; }
  const JointArray& motor_tau() const { return motor_tau_; }

  JointArray target{};
  JointActuation act;
  Vec3 push{0};

 private:
  const Impl* owner_;
  Vec3 n_;
  double mu_s_, mu_d_, c_;
  double stick_length_, stick_speed_, damping_cap_;
  mutable std::vector<ContactState> contacts_;
  mutable JointArray motor_tau_{};
};

RobotSystem::RobotSystem(const proto::RobotDescription& robot, const DomainRandomization& dr,
                         const SimOptions& options, const JointActuation& act,
                         const Eigen::Vector3d& normal, double dissipation)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.robot = robot;
  const auto& p = robot.profile();
  m.la = robot.has_abduction_link_length() ? robot.abduction_link_length() : p.abduction_length();
  m.lt = robot.has_thigh_link_length() ? robot.thigh_link_length() : p.thigh_length();
  m.ls = robot.has_shank_link_length() ? robot.shank_link_length() : p.shank_length();
  const double foot_r = robot.foot_radius();
  const double foot_m = std::max(robot.foot_mass(), 1e-6);

  // Trunk: base mass (+ randomised added mass) with the description's principal inertia,
  // scaled with the mass, about the (offset) centre of mass.
  m.trunk_mass = p.base_mass() + dr.added_base_mass;
  const double mscale = m.trunk_mass / p.base_mass();
  m.trunk_com = ToVec3(dr.com_offset);
  const auto& ti = robot.trunk_inertia();
  const Inertia trunk_central(mscale * ti.x(), mscale * ti.y(), mscale * ti.z());
  const SimTK::Body::Rigid trunk_body(Combine({{m.trunk_mass, m.trunk_com, trunk_central}}));
  m.trunk = SimTK::MobilizedBody::Free(m.matter.Ground(), Transform(), trunk_body, Transform());

  // Leg links. The abduction link is a small solid at half its offset; the thigh a rod whose
  // centre of mass sits a quarter down (the knee motor lives near the hip on all three robots);
  // the shank a rod with its centre halfway, plus the foot as a solid sphere at its end.
  const double r_link = 0.1 * m.lt;
  const double ma = p.abduction_mass(), mt = p.thigh_mass(), ms = p.shank_mass();
  const Rotation about_x(SimTK::Pi / 2, SimTK::YAxis);   // pin z -> trunk x
  const Rotation about_y(-SimTK::Pi / 2, SimTK::XAxis);  // pin z -> y
  const auto& ho = robot.hip_offset();
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const double sx = IsFrontLeg(leg) ? 1.0 : -1.0, sy = IsLeftLeg(leg) ? 1.0 : -1.0;
    const Vec3 hip(sx * ho.x(), sy * ho.y(), ho.z());
    const SimTK::Body::Rigid abd_body(
        Combine({{std::max(ma, 1e-6), Vec3(0, sy * 0.5 * m.la, 0),
                  Inertia(0.4 * std::max(ma, 1e-6) * r_link * r_link)}}));
    const SimTK::Body::Rigid thigh_body(
        Combine({{std::max(mt, 1e-6), Vec3(0, 0, -0.25 * m.lt), RodInertia(std::max(mt, 1e-6), m.lt, r_link)}}));
    const SimTK::Body::Rigid shank_body(
        Combine({{std::max(ms, 1e-6), Vec3(0, 0, -0.5 * m.ls), RodInertia(std::max(ms, 1e-6), m.ls, 0.5 * r_link)},
                 {foot_m, Vec3(0, 0, -m.ls), Inertia(0.4 * foot_m * foot_r * foot_r)}}));
    m.joints[JointIndex(leg, 0)] = SimTK::MobilizedBody::Pin(
        m.trunk, Transform(about_x, hip), abd_body, Transform(about_x, Vec3(0)));
    m.joints[JointIndex(leg, 1)] = SimTK::MobilizedBody::Pin(
        m.joints[JointIndex(leg, 0)], Transform(about_y, Vec3(0, sy * m.la, 0)), thigh_body,
        Transform(about_y, Vec3(0)));
    m.joints[JointIndex(leg, 2)] = SimTK::MobilizedBody::Pin(
        m.joints[JointIndex(leg, 1)], Transform(about_y, Vec3(0, 0, -m.lt)), shank_body,
        Transform(about_y, Vec3(0)));
  }
  m.total_mass = m.trunk_mass + kNumLegs * (ma + mt + ms + robot.foot_mass());

  SimTK::Force::Gravity(m.forces, m.matter, SimTK::UnitVec3(0, 0, -1), 9.81);

  // Contact spheres: feet, knees, the trunk box's corners (small spheres inset so that their
  // surfaces touch the box's corners).
  const double e_mod = robot.contact_stiffness();
  auto hertz = [&](double r) { return 4.0 / 3.0 * e_mod * std::sqrt(r); };
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const int shank = 1 + JointIndex(leg, 2);
    m.spheres.push_back({ContactSphere::kFoot, leg, shank, Eigen::Vector3d(0, 0, -m.ls), foot_r,
                         hertz(foot_r)});
  }
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const int shank = 1 + JointIndex(leg, 2);
    m.spheres.push_back({ContactSphere::kKnee, leg, shank, Eigen::Vector3d::Zero(),
                         robot.knee_radius(), hertz(robot.knee_radius())});
  }
  const auto& ts = robot.trunk_size();
  for (int i = 0; i < 8; ++i) {
    const Eigen::Vector3d c((i & 1 ? 0.5 : -0.5) * ts.x(), (i & 2 ? 0.5 : -0.5) * ts.y(),
                            (i & 4 ? 0.5 : -0.5) * ts.z());
    const Eigen::Vector3d inset = -kCornerRadius * c.cwiseSign();
    m.spheres.push_back({ContactSphere::kTrunk, -1, 0, c + inset, kCornerRadius,
                         hertz(kCornerRadius)});
  }

  // Contact damping cap (normal and friction): keep damping * dt / m_tip <= 0.5 for the explicit
  // step, m_tip = shank / 3 + foot, the effective mass of the shank's tip about the knee.
  const double damping_cap = 0.5 * (ms / 3.0 + foot_m) / options.physics_dt;
  JointActuation a = act;
  a.friction = dr.joint_friction;
  m.force = new Impl::Force(&m, a, ToVec3(normal), dr.ground_friction, dissipation, options,
                            damping_cap);
  SimTK::Force::Custom(m.forces, m.force);  // the subsystem owns the implementation

  m.state = m.system.realizeTopology();
  m.system.realizeModel(m.state);
}

RobotSystem::~RobotSystem() = default;

void RobotSystem::Place(const Eigen::Matrix3d& R, const Eigen::Vector3d& p, const JointArray& q) {
  Impl& m = *impl_;
  SimTK::Mat33 r;
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) r(i, j) = R(i, j);
  m.trunk.setQToFitTransform(m.state, Transform(Rotation(r, true), ToVec3(p)));
  m.trunk.setUToFitVelocity(m.state, SpatialVec(Vec3(0), Vec3(0)));
  for (int j = 0; j < kNumJoints; ++j) {
    m.joints[j].setOneQ(m.state, 0, q[j]);
    m.joints[j].setOneU(m.state, 0, 0.0);
  }
  m.force->FreeAnchors();
  m.system.realize(m.state, SimTK::Stage::Position);
}

std::vector<Eigen::Vector3d> RobotSystem::SphereCentres() const {
  Impl& m = *impl_;
  m.system.realize(m.state, SimTK::Stage::Position);
  std::vector<Eigen::Vector3d> out;
  for (const auto& sp : m.spheres)
    out.push_back(ToEigen(m.Body(sp.body).getBodyTransform(m.state) * ToVec3(sp.station)));
  return out;
}

void RobotSystem::SetTargets(const JointArray& q_target) {
  impl_->force->target = q_target;
  impl_->state.invalidateAllCacheAtOrAbove(SimTK::Stage::Dynamics);
}

void RobotSystem::SetGains(const JointArray& kp, const JointArray& kd) {
  impl_->force->act.kp = kp;
  impl_->force->act.kd = kd;
  impl_->state.invalidateAllCacheAtOrAbove(SimTK::Stage::Dynamics);
}

void RobotSystem::SetPush(const Eigen::Vector3d& force) {
  impl_->force->push = ToVec3(force);
  impl_->state.invalidateAllCacheAtOrAbove(SimTK::Stage::Dynamics);
}

unsigned RobotSystem::Step(double dt) {
  Impl& m = *impl_;
  SimTK::State& st = m.state;
  // Semi-explicit Euler: u+ = u + dt udot(q, u); q+ = q + dt N(q) u+.
  m.system.realize(st, SimTK::Stage::Acceleration);
  m.udot = st.getUDot();
  unsigned touched = 0;
  const auto& contacts = m.force->contacts();
  for (size_t i = 0; i < m.spheres.size(); ++i) {
    if (!contacts[i].active) continue;
    if (m.spheres[i].kind == ContactSphere::kTrunk) touched |= 1u;
    if (m.spheres[i].kind == ContactSphere::kKnee) touched |= 2u << m.spheres[i].leg;
  }
  m.force->UpdateAnchors();
  st.updU() += dt * m.udot;
  m.matter.multiplyByN(st, false, st.getU(), m.qdot);
  SimTK::Vector& q = st.updQ();
  q += dt * m.qdot;
  // Renormalise the trunk's quaternion (the first four q's of the free mobilizer).
  const int q0 = m.trunk.getFirstQIndex(st);
  double norm = 0;
  for (int i = 0; i < 4; ++i) norm += q[q0 + i] * q[q0 + i];
  norm = std::sqrt(norm);
  for (int i = 0; i < 4; ++i) q[q0 + i] /= norm;
  st.updTime() += dt;
  return touched;
}

BaseState RobotSystem::Read() const {
  Impl& m = *impl_;
  m.system.realize(m.state, SimTK::Stage::Velocity);
  BaseState b;
  b.time = m.state.getTime();
  const Transform& X = m.trunk.getBodyTransform(m.state);
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j) b.R(i, j) = X.R().asMat33()(i, j);
  b.p = ToEigen(X.p());
  const SpatialVec& V = m.trunk.getBodyVelocity(m.state);
  b.w = ToEigen(V[0]);
  b.v = ToEigen(V[1]);
  for (int j = 0; j < kNumJoints; ++j) {
    b.q[j] = m.joints[j].getOneQ(m.state, 0);
    b.qd[j] = m.joints[j].getOneU(m.state, 0);
  }
  return b;
}

const std::vector<ContactSphere>& RobotSystem::spheres() const { return impl_->spheres; }

std::vector<ContactInfo> RobotSystem::Contacts() const {
  Impl& m = *impl_;
  m.system.realize(m.state, SimTK::Stage::Dynamics);
  std::vector<ContactInfo> out(m.spheres.size());
  const auto& cs = m.force->contacts();
  for (size_t i = 0; i < out.size(); ++i) {
    out[i].active = cs[i].active;
    out[i].sliding = cs[i].sliding;
    out[i].depth = cs[i].depth;
    out[i].normal_force = cs[i].normal_force;
    out[i].centre = ToEigen(cs[i].centre);
    out[i].force = ToEigen(cs[i].force);
  }
  return out;
}

JointArray RobotSystem::MotorTorque() const {
  impl_->system.realize(impl_->state, SimTK::Stage::Dynamics);
  return impl_->force->motor_tau();
}

double RobotSystem::TotalEnergy() const {
  impl_->system.realize(impl_->state, SimTK::Stage::Dynamics);
  return impl_->system.calcEnergy(impl_->state);
}

double RobotSystem::KineticEnergy() const {
  impl_->system.realize(impl_->state, SimTK::Stage::Velocity);
  return impl_->matter.calcKineticEnergy(impl_->state);
}

std::array<Eigen::Vector3d, 4> RobotSystem::LegPoints(int leg) const {
  Impl& m = *impl_;
  m.system.realize(m.state, SimTK::Stage::Position);
  std::array<Eigen::Vector3d, 4> out;
  for (int k = 0; k < 3; ++k)
    out[k] = ToEigen(m.joints[JointIndex(leg, k)].getBodyOriginLocation(m.state));
  out[3] = ToEigen(m.joints[JointIndex(leg, 2)].getBodyTransform(m.state) * Vec3(0, 0, -m.ls));
  return out;
}

double RobotSystem::total_mass() const { return impl_->total_mass; }
double RobotSystem::shank_length() const { return impl_->ls; }

}  // namespace morphd::sim
