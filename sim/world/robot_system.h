// The Simbody model of one quadruped, built from its robot description: a free trunk and, per
// leg, an abduction link, a thigh and a shank with the foot sphere, joined by pin joints in the
// joint order and signs of proto/joints.h. One Force::Custom computes everything that is not
// gravity: joint PD with torque and speed-torque limits, joint friction, joint limit stops,
// ground contact of feet, knees and trunk corners, and pushes. This class also integrates it
// (fixed-step semi-explicit Euler).
//
// The interface is free of Simbody types (pimpl): Simbody 3.7's headers compile only as C++17,
// so robot_system.cc is built in its own C++17 library (see params.h). Internal to sim/world
// (World is the interface). Not thread-safe.
#pragma once

#include <Eigen/Core>
#include <array>
#include <memory>
#include <vector>

#include "proto/joints.h"
#include "proto/robot.pb.h"
#include "sim/world/params.h"

namespace morphd::sim {

// A sphere that touches the terrain: a foot, a knee or a trunk corner.
struct ContactSphere {
  enum Kind { kFoot, kKnee, kTrunk };
  Kind kind = kFoot;
  int leg = -1;              // 0..3 for feet and knees, -1 for the trunk
  int body = 0;              // 0 trunk, 1 + j the body after joint j
  Eigen::Vector3d station = Eigen::Vector3d::Zero();  // m, sphere centre in the body frame (3)
  double radius = 0;         // m
  double hertz = 0;          // N / m^1.5, (4/3) E sqrt(radius)
};

// What one contact did at the last force evaluation.
struct ContactInfo {
  bool active = false;       // penetrating the terrain
  bool sliding = false;      // friction saturated (on the cone)
  double depth = 0;          // m
  double normal_force = 0;   // N
  Eigen::Vector3d centre = Eigen::Vector3d::Zero();  // m, world, sphere centre (3)
  Eigen::Vector3d force = Eigen::Vector3d::Zero();   // N, world, total force on the robot (3)
};

// Per-joint actuation parameters, joint order.
struct JointActuation {
  JointArray kp{}, kd{};            // N m/rad, N m s/rad
  JointArray effort{};              // N m
  JointArray velocity{};            // rad/s
  JointArray lower{}, upper{};      // rad
  double friction = 0.1;            // N m, Coulomb
};

// The trunk's and joints' state as read after a step.
struct BaseState {
  double time = 0;                                    // s
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();    // (3x3) trunk to world rotation
  Eigen::Vector3d p = Eigen::Vector3d::Zero();        // m, trunk origin, world (3)
  Eigen::Vector3d v = Eigen::Vector3d::Zero();        // m/s, trunk origin velocity, world (3)
  Eigen::Vector3d w = Eigen::Vector3d::Zero();        // rad/s, trunk angular velocity, world (3)
  JointArray q{}, qd{};                               // rad, rad/s
};

class RobotSystem {
 public:
  // Builds the system for `robot` (masses with `dr`'s added mass and centre-of-mass offset) on
  // the terrain plane through the origin with unit normal `normal` (world). `dissipation` is the
  // Hunt-Crossley c (s/m), `mu_static` the ground friction.
  RobotSystem(const proto::RobotDescription& robot, const DomainRandomization& dr,
              const SimOptions& options, const JointActuation& act,
              const Eigen::Vector3d& normal, double dissipation);
  ~RobotSystem();
  RobotSystem(const RobotSystem&) = delete;
  RobotSystem& operator=(const RobotSystem&) = delete;

  // Puts the trunk at (R, p) and the joints at q, all at rest; frees every stick anchor.
  void Place(const Eigen::Matrix3d& R, const Eigen::Vector3d& p, const JointArray& q);
  // Sphere centres (m, world) at the current configuration, in spheres() order.
  std::vector<Eigen::Vector3d> SphereCentres() const;

  // Control inputs, held until changed: absolute joint targets (rad), gains, a push (N, world,
  // at the trunk's centre of mass).
  void SetTargets(const JointArray& q_target);
  void SetGains(const JointArray& kp, const JointArray& kd);
  void SetPush(const Eigen::Vector3d& force);

  // One physics step of `dt` seconds. Returns the contacts at the step's start in `touched`
  // form: bit 0 set when a trunk corner touched, bits 1..4 when knee FL..RR touched.
  unsigned Step(double dt);

  BaseState Read() const;
  const std::vector<ContactSphere>& spheres() const;
  std::vector<ContactInfo> Contacts() const;   // at the current state
  JointArray MotorTorque() const;              // N m, at the current state
  double TotalEnergy() const;                  // J: kinetic + gravity + springs
  double KineticEnergy() const;                // J
  // World positions (m) of a leg's abduction axis, hip joint, knee joint and foot centre.
  std::array<Eigen::Vector3d, 4> LegPoints(int leg) const;

  double total_mass() const;   // kg
  double shank_length() const; // m

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace morphd::sim
