// Analytic kinematics of one 3-DOF quadruped leg (abduction about trunk +x, hip and knee about
// the thigh frame's +y), in the joint order and signs of proto/joints.h, built from a
// RobotDescription. Positions are of the foot sphere's centre, in the trunk frame (m).
// LegGeometry is a pure value type, thread-safe to share once built; TrunkVelocityEstimator (the
// observation's velocity estimate, below) keeps state and is one per robot.
#pragma once

#include <Eigen/Core>
#include <array>

#include "proto/robot.h"

namespace morphd::kin {

struct LegGeometry {
  Eigen::Vector3d hip;    // (3) m, abduction joint position in the trunk frame
  double side = 1.0;      // +1 left legs, -1 right legs
  double abduction = 0;   // m, lateral offset from the abduction axis to the thigh joint
  double thigh = 0;       // m, hip joint to knee joint
  double shank = 0;       // m, knee joint to foot centre
};

// The four legs' geometry (FL, FR, RL, RR). Uses the description's *_link_length fields where
// set (the simulated links), else the Table I profile lengths.
std::array<LegGeometry, kNumLegs> LegGeometries(const proto::RobotDescription& d);

// Foot centre in the trunk frame for joint angles q = (abduction, hip, knee), rad.
Eigen::Vector3d LegForward(const LegGeometry& g, const Eigen::Vector3d& q);

// d(foot position)/dq, 3x3, m/rad, at q.
Eigen::Matrix3d LegJacobian(const LegGeometry& g, const Eigen::Vector3d& q);

// A foot carries load when the magnitude of its measured force exceeds this fraction of the
// robot's weight (RobotWeightNewtons): about 6 N for Go1, 36 N for Stoch 5.
inline constexpr double kFootLoadFraction = 0.05;

// The robot's weight, N: g times the trunk, the four legs' links and feet of the description.
double RobotWeightNewtons(const proto::RobotDescription& d);

// The trunk-velocity estimate that observation layout 3 carries (proto/observation.h), the one
// code the simulator (sim/world, from its contact forces) and the robot daemons (clients/, from
// the foot-force sensors) both run, so the policy sees the same estimate in training and on the
// robot. Per tick: each foot whose force exceeds kFootLoadFraction of the weight is taken to be
// at rest on the ground and gives v = -(J(q_leg) dq_leg + gyro x p_foot) (trunk frame); the
// estimate is their mean. With no foot loaded (flight) the last estimate is held. Not
// thread-safe; one per robot.
class TrunkVelocityEstimator {
 public:
  explicit TrunkVelocityEstimator(const proto::RobotDescription& d);
  // Forgets the held estimate (zero), as at the start of an episode or a session.
  void Reset();
  // foot_force_n: force magnitude per foot, N, legs FL, FR, RL, RR. Returns the estimate, m/s.
  const Eigen::Vector3d& Update(const JointArray& q, const JointArray& dq,
                                const Eigen::Vector3d& gyro,
                                const std::array<double, kNumLegs>& foot_force_n);
  const Eigen::Vector3d& velocity() const { return velocity_; }
  int feet() const { return feet_; }      // loaded feet at the last update (0 = held)
  double load_threshold_n() const { return threshold_n_; }

 private:
  std::array<LegGeometry, kNumLegs> legs_;
  double threshold_n_ = 0;
  Eigen::Vector3d velocity_ = Eigen::Vector3d::Zero();
  int feet_ = 0;
};

struct IkResult {
  Eigen::Vector3d q;     // (3) rad: abduction, hip, knee (knee <= 0, bent backward)
  bool reachable = true; // false when the target was clamped onto the workspace
};

// Joint angles that put the foot centre at `foot` (trunk frame, m), on the branch with the knee
// bent backward (knee <= 0) and the foot below the thigh joint in the leg plane. Targets out of reach are
// projected onto the nearest reachable point (leg length clamped to [5%, 99%] of its range),
// with reachable = false. Never throws; always returns finite angles.
IkResult LegInverse(const LegGeometry& g, const Eigen::Vector3d& foot);

}  // namespace morphd::kin
