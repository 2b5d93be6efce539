#include "proto/leg_kinematics.h"

#include <google/protobuf/descriptor.h>
#include <google/protobuf/message.h>

#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>

namespace morphd::kin {
namespace {

// Reads an optional double field by name, so this compiles whether or not the description
// carries the simulated-link fields.
double FieldOr(const proto::RobotDescription& d, const char* name, double fallback) {
  const auto* f = d.GetDescriptor()->FindFieldByName(name);
  if (!f || f->cpp_type() != google::protobuf::FieldDescriptor::CPPTYPE_DOUBLE) return fallback;
  const auto* r = d.GetReflection();
  return r->HasField(d, f) ? r->GetDouble(d, f) : fallback;
}

}  // namespace

std::array<LegGeometry, kNumLegs> LegGeometries(const proto::RobotDescription& d) {
  std::array<LegGeometry, kNumLegs> out;
  const auto& p = d.profile();
  const double abd = FieldOr(d, "abduction_link_length", p.abduction_length());
  const double thigh = FieldOr(d, "thigh_link_length", p.thigh_length());
  const double shank = FieldOr(d, "shank_link_length", p.shank_length());
  for (int leg = 0; leg < kNumLegs; ++leg) {
    LegGeometry& g = out[leg];
    const double sx = IsFrontLeg(leg) ? 1.0 : -1.0;
    g.side = IsLeftLeg(leg) ? 1.0 : -1.0;
    g.hip = Eigen::Vector3d(sx * d.hip_offset().x(), g.side * d.hip_offset().y(), d.hip_offset().z());
    g.abduction = abd;
    g.thigh = thigh;
    g.shank = shank;
  }
  return out;
}

Eigen::Vector3d LegForward(const LegGeometry& g, const Eigen::Vector3d& q) {
  const double a = q[0], h = q[1], k = q[2];
  // In the abduction frame: lateral offset, then the sagittal two-link chain.
  const double x = -g.thigh * std::sin(h) - g.shank * std::sin(h + k);
  const double z = -g.thigh * std::cos(h) - g.shank * std::cos(h + k);
  const double y = g.side * g.abduction;
  const double ca = std::cos(a), sa = std::sin(a);
  return g.hip + Eigen::Vector3d(x, ca * y - sa * z, sa * y + ca * z);
}

Eigen::Matrix3d LegJacobian(const LegGeometry& g, const Eigen::Vector3d& q) {
  const double a = q[0], h = q[1], k = q[2];
  const double z = -g.thigh * std::cos(h) - g.shank * std::cos(h + k);
  const double y = g.side * g.abduction;
  const double dxdh = -g.thigh * std::cos(h) - g.shank * std::cos(h + k);
  const double dxdk = -g.shank * std::cos(h + k);
  const double dzdh = g.thigh * std::sin(h) + g.shank * std::sin(h + k);
  const double dzdk = g.shank * std::sin(h + k);
  const double ca = std::cos(a), sa = std::sin(a);
  Eigen::Matrix3d J;
  J.col(0) << 0, -sa * y - ca * z, ca * y - sa * z;
  J.col(1) << dxdh, -sa * dzdh, ca * dzdh;
  J.col(2) << dxdk, -sa * dzdk, ca * dzdk;
  return J;
}

double RobotWeightNewtons(const proto::RobotDescription& d) {
  const auto& p = d.profile();
  const double per_leg = p.abduction_mass() + p.thigh_mass() + p.shank_mass() + d.foot_mass();
  return 9.81 * (p.base_mass() + kNumLegs * per_leg);
}

TrunkVelocityEstimator::TrunkVelocityEstimator(const proto::RobotDescription& d,
                                               const ContactRule& rule)
    : legs_(LegGeometries(d)),
      threshold_n_(rule.foot_fraction * RobotWeightNewtons(d)),
      stance_threshold_n_(rule.stance_fraction * RobotWeightNewtons(d)),
      stance_feet_(rule.stance_feet) {}

void TrunkVelocityEstimator::Reset() {
  velocity_.setZero();
  feet_ = 0;
}

const Eigen::Vector3d& TrunkVelocityEstimator::Update(
    const JointArray& q, const JointArray& dq, const Eigen::Vector3d& gyro,
    const std::array<double, kNumLegs>& foot_force_n) {
  // The feet over `threshold`, written so that a NaN force reads as no load.
  std::array<bool, kNumLegs> use{};
  const auto over = [&](double threshold) {
    int n = 0;
    for (int leg = 0; leg < kNumLegs; ++leg) n += use[leg] = foot_force_n[leg] > threshold;
    return n;
  };
  if (over(threshold_n_) == 0 && over(stance_threshold_n_) < stance_feet_) use.fill(false);
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int feet = 0;
  for (int leg = 0; leg < kNumLegs; ++leg) {
    if (!use[leg]) continue;
    const Eigen::Vector3d ql(q[3 * leg], q[3 * leg + 1], q[3 * leg + 2]);
    const Eigen::Vector3d dql(dq[3 * leg], dq[3 * leg + 1], dq[3 * leg + 2]);
    const Eigen::Vector3d p = LegForward(legs_[leg], ql);
    sum -= LegJacobian(legs_[leg], ql) * dql + gyro.cross(p);
    ++feet;
  }
  feet_ = feet;
  if (feet > 0 && sum.allFinite()) velocity_ = sum / feet;
  return velocity_;
}

IkResult LegInverse(const LegGeometry& g, const Eigen::Vector3d& foot) {
  IkResult r;
  const Eigen::Vector3d p = foot - g.hip;
  const double y0 = g.side * g.abduction;
  // Abduction: the foot's (y, z) is the rotated (y0, z_leg), with z_leg < 0.
  double yz2 = p.y() * p.y() + p.z() * p.z();
  const double min_sag = 1e-3;
  if (yz2 < y0 * y0 + min_sag * min_sag) {
    yz2 = y0 * y0 + min_sag * min_sag;
    r.reachable = false;
  }
  double z_leg = -std::sqrt(yz2 - y0 * y0);
  const double a = std::atan2(p.z(), p.y()) - std::atan2(z_leg, y0);
  // Sagittal two-link chain to (x, z_leg).
  double x = p.x();
  double d = std::hypot(x, z_leg);
  const double lmax = 0.99 * (g.thigh + g.shank);
  const double lmin = std::max(std::abs(g.thigh - g.shank) + 0.05 * (g.thigh + g.shank),
                               0.05 * (g.thigh + g.shank));
  if (d > lmax || d < lmin) {
    const double dc = std::clamp(d, lmin, lmax);
    if (d < 1e-9) {
      x = 0;
      z_leg = -dc;
    } else {
      x *= dc / d;
      z_leg *= dc / d;
    }
    d = dc;
    r.reachable = false;
  }
  const double c = std::clamp((d * d - g.thigh * g.thigh - g.shank * g.shank) /
                                  (2 * g.thigh * g.shank), -1.0, 1.0);
  const double k = -std::acos(c);
  const double A = g.thigh + g.shank * std::cos(k), B = g.shank * std::sin(k);
  const double h = std::atan2(-x, -z_leg) - std::atan2(B, A);
  auto wrap = [](double v) { return std::remainder(v, 2 * M_PI); };
  r.q = Eigen::Vector3d(wrap(a), wrap(h), k);
  return r;
}

}  // namespace morphd::kin
