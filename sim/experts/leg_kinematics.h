// Analytic kinematics of one 3-DOF quadruped leg (abduction about trunk +x, hip and knee about
// the thigh frame's +y), in the joint order and signs of proto/joints.h, built from a
// RobotDescription. Positions are of the foot sphere's centre, in the trunk frame (m).
// Pure value type; thread-safe to share once built.
#pragma once

#include <Eigen/Core>
#include <array>

#include "proto/robot.h"

namespace morphd::experts {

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

// A kinematic estimate of the trunk's linear velocity, trunk frame (m/s), from what a robot
// measures: joint angles q and velocities dq (joint order of proto/joints.h) and the gyroscope.
// A foot at rest on the ground gives v = -(J(q_leg) dq_leg + gyro x p_foot); the feet taken to be
// on the ground are those within `contact_band` m of the lowest along the trunk's -z (no contact
// sensor), and their estimates are averaged. In flight or while feet slip it is wrong by the
// feet's own motion. Candidate observation feature for the learned policy (issue 13): the
// expert reads the true velocity, the policy's history has none; measured in
// tests/sim/experts/leg_kinematics_test.cc (TrunkVelocityFromLegsTracksTheTrueVelocity).
struct LegVelocityEstimate {
  Eigen::Vector3d velocity = Eigen::Vector3d::Zero();
  int feet = 0;  // feet the estimate averages (1..4)
};
LegVelocityEstimate TrunkVelocityFromLegs(const std::array<LegGeometry, kNumLegs>& legs,
                                          const JointArray& q, const JointArray& dq,
                                          const Eigen::Vector3d& gyro, double contact_band = 0.02);

struct IkResult {
  Eigen::Vector3d q;     // (3) rad: abduction, hip, knee (knee <= 0, bent backward)
  bool reachable = true; // false when the target was clamped onto the workspace
};

// Joint angles that put the foot centre at `foot` (trunk frame, m), on the branch with the knee
// bent backward (knee <= 0) and the foot below the thigh joint in the leg plane. Targets out of reach are
// projected onto the nearest reachable point (leg length clamped to [5%, 99%] of its range),
// with reachable = false. Never throws; always returns finite angles.
IkResult LegInverse(const LegGeometry& g, const Eigen::Vector3d& foot);

}  // namespace morphd::experts
