#include "proto/robot.h"

#include <cmath>
#include <sstream>

#include "proto/textproto.h"

namespace morphd {
namespace {

const proto::JointSpec& Spec(const proto::RobotDescription& d, int kind) {
  switch (kind) {
    case 0: return d.abduction();
    case 1: return d.hip();
    default: return d.knee();
  }
}

template <typename F>
JointArray PerJoint(const proto::RobotDescription& d, F f) {
  JointArray out{};
  for (int leg = 0; leg < kNumLegs; ++leg)
    for (int k = 0; k < kJointsPerLeg; ++k) out[JointIndex(leg, k)] = f(leg, k, Spec(d, k));
  return out;
}

std::string Range(const char* name, double v, double lo, double hi, const char* unit) {
  if (std::isfinite(v) && v > lo && v <= hi) return "";
  std::ostringstream os;
  os << name << " must be in (" << lo << ", " << hi << "] " << unit << ", got " << v;
  return os.str();
}

}  // namespace

std::string ValidateRobotProfile(const proto::RobotProfile& p) {
  const struct { const char* name; bool has; double v, lo, hi; const char* unit; } checks[] = {
      {"profile.body_length", p.has_body_length(), p.body_length(), 0.05, 3.0, "m"},
      {"profile.body_width", p.has_body_width(), p.body_width(), 0.02, 2.0, "m"},
      {"profile.abduction_length", p.has_abduction_length(), p.abduction_length(), 0.0, 1.0, "m"},
      {"profile.thigh_length", p.has_thigh_length(), p.thigh_length(), 0.02, 2.0, "m"},
      {"profile.shank_length", p.has_shank_length(), p.shank_length(), 0.02, 2.0, "m"},
      {"profile.base_mass", p.has_base_mass(), p.base_mass(), 0.1, 500.0, "kg"},
      {"profile.abduction_mass", p.has_abduction_mass(), p.abduction_mass(), 0.0, 50.0, "kg"},
      {"profile.thigh_mass", p.has_thigh_mass(), p.thigh_mass(), 0.0, 50.0, "kg"},
      {"profile.shank_mass", p.has_shank_mass(), p.shank_mass(), 0.0, 50.0, "kg"},
  };
  for (const auto& c : checks) {
    if (!c.has) return std::string(c.name) + " is missing";
    if (auto e = Range(c.name, c.v, c.lo, c.hi, c.unit); !e.empty()) return e;
  }
  return "";
}

std::string ValidateRobotDescription(const proto::RobotDescription& d) {
  if (d.name().empty()) return "name is missing";
  if (!d.has_profile()) return "profile is missing";
  if (auto e = ValidateRobotProfile(d.profile()); !e.empty()) return e;
  if (auto e = Range("foot_radius", d.foot_radius(), 0.0, 0.2, "m"); !e.empty()) return e;
  for (int k = 0; k < kJointsPerLeg; ++k) {
    const auto& s = Spec(d, k);
    const std::string n(kJointKindNames[k]);
    if (!(s.lower() < s.upper())) return n + ".lower must be below " + n + ".upper";
    if (s.default_angle() < s.lower() || s.default_angle() > s.upper())
      return n + ".default_angle lies outside [lower, upper]";
    if (auto e = Range((n + ".effort").c_str(), s.effort(), 0.0, 5000.0, "N m"); !e.empty()) return e;
    if (auto e = Range((n + ".velocity").c_str(), s.velocity(), 0.0, 200.0, "rad/s"); !e.empty()) return e;
    if (auto e = Range((n + ".kp").c_str(), s.kp(), 0.0, 1e5, "N m/rad"); !e.empty()) return e;
    if (!(s.kd() >= 0 && std::isfinite(s.kd()))) return n + ".kd must be >= 0";
  }
  return "";
}

proto::RobotDescription LoadRobotDescription(const std::string& path) {
  proto::RobotDescription d;
  LoadTextProtoFile(path, &d);
  if (auto e = ValidateRobotDescription(d); !e.empty()) throw ConfigError(path + ": " + e);
  return d;
}

std::array<float, obs::kProfileDim> ProfileVector(const proto::RobotProfile& p) {
  return {static_cast<float>(p.body_length()),    static_cast<float>(p.body_width()),
          static_cast<float>(p.abduction_length()), static_cast<float>(p.thigh_length()),
          static_cast<float>(p.shank_length()),   static_cast<float>(p.base_mass()),
          static_cast<float>(p.abduction_mass()), static_cast<float>(p.thigh_mass()),
          static_cast<float>(p.shank_mass())};
}

JointArray DefaultJointAngles(const proto::RobotDescription& d) {
  return PerJoint(d, [&](int leg, int k, const proto::JointSpec& s) {
    if (k == 0) return IsLeftLeg(leg) ? s.default_angle() : -s.default_angle();
    if (k == 1 && !IsFrontLeg(leg) && d.has_rear_hip_default_angle())
      return d.rear_hip_default_angle();
    return s.default_angle();
  });
}
JointArray JointLower(const proto::RobotDescription& d) {
  return PerJoint(d, [](int leg, int k, const proto::JointSpec& s) {
    return (k == 0 && !IsLeftLeg(leg)) ? -s.upper() : s.lower();
  });
}
JointArray JointUpper(const proto::RobotDescription& d) {
  return PerJoint(d, [](int leg, int k, const proto::JointSpec& s) {
    return (k == 0 && !IsLeftLeg(leg)) ? -s.lower() : s.upper();
  });
}
JointArray JointEffort(const proto::RobotDescription& d) {
  return PerJoint(d, [](int, int, const proto::JointSpec& s) { return s.effort(); });
}
JointArray JointVelocity(const proto::RobotDescription& d) {
  return PerJoint(d, [](int, int, const proto::JointSpec& s) { return s.velocity(); });
}
JointArray JointKp(const proto::RobotDescription& d) {
  return PerJoint(d, [](int, int, const proto::JointSpec& s) { return s.kp(); });
}
JointArray JointKd(const proto::RobotDescription& d) {
  return PerJoint(d, [](int, int, const proto::JointSpec& s) { return s.kd(); });
}

}  // namespace morphd
