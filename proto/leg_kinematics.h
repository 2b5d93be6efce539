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

// Which feet the velocity estimate trusts, as fractions of the robot's weight
// (RobotWeightNewtons). A foot counts when its measured force exceeds foot_fraction; when no foot
// does (the weight shared by three or four feet, as in a stand), the feet over stance_fraction
// count, provided at least stance_feet of them do; otherwise the estimate is held. A lightly
// loaded foot (touching down, lifting off) rolls and slips, and its kinematic velocity is wrong:
// measured against the simulator's true velocity (models/policies/README.md, "v10 candidates", the
// contact-rule table), counting every foot over 5 % of the weight left Go1 bound biased +0.1 m/s.
struct ContactRule {
  double foot_fraction = 0.40;    // Go1 about 44 N, Stoch 5 about 290 N
  double stance_fraction = 0.15;
  int stance_feet = 3;
};

// The robot's weight, N: g times the trunk, the four legs' links and feet of the description.
double RobotWeightNewtons(const proto::RobotDescription& d);

// The trunk-velocity estimate that observation layout 3 carries (proto/observation.h), the one
// code the simulator (sim/world, from its contact forces) and the robot daemons (clients/, from
// the foot-force sensors) both run, so the policy sees the same estimate in training and on the
// robot. Per tick: each foot the ContactRule counts is taken to be at rest on the ground and
// gives v = -(J(q_leg) dq_leg + gyro x p_foot) (trunk frame); the estimate is their mean. When
// the rule counts no foot (flight, a light touchdown) the last estimate is held. Not
// thread-safe; one per robot.
class TrunkVelocityEstimator {
 public:
  explicit TrunkVelocityEstimator(const proto::RobotDescription& d, const ContactRule& rule = {});
  // Forgets the held estimate (zero), as at the start of an episode or a session.
  void Reset();
  // foot_force_n: force magnitude per foot, N, legs FL, FR, RL, RR. Returns the estimate, m/s.
  const Eigen::Vector3d& Update(const JointArray& q, const JointArray& dq,
                                const Eigen::Vector3d& gyro,
                                const std::array<double, kNumLegs>& foot_force_n);
  const Eigen::Vector3d& velocity() const { return velocity_; }
  int feet() const { return feet_; }      // feet counted at the last update (0 = held)
  double load_threshold_n() const { return threshold_n_; }         // foot_fraction, N
  double stance_threshold_n() const { return stance_threshold_n_; }  // stance_fraction, N

 private:
  std::array<LegGeometry, kNumLegs> legs_;
  double threshold_n_ = 0;
  double stance_threshold_n_ = 0;
  int stance_feet_ = 0;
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
