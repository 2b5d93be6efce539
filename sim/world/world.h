// The simulated world: one quadruped (built from its robot description, proto/robot.proto) on
// one terrain (flat or an inclined plane), stepped by Simbody at a fixed physics step with joint
// PD to held targets. The experts, the evaluation runner and the farm build on this interface.
//
// Frames and units (SI throughout: m, kg, s, rad, N, N m):
//   world: z up (against gravity), x the uphill direction of the slope, y left. The terrain is
//          the plane through the origin with normal (-sin s, 0, cos s) for slope s: walking +x
//          climbs when slope_deg > 0, descends when < 0.
//   trunk: x forward, y left, z up, origin at the trunk's geometric centre (hip rectangle
//          centre); the trunk's centre of mass sits at the origin plus com_offset.
//   joints: proto/joints.h order and Unitree's signs.
//   feet:  a foot position is its sphere's centre; a foot force is the total ground force on it
//          (normal + friction) in the world frame.
//
// Physics: Simbody 3.7 multibody (free trunk, 3 pin joints per leg), integrated by this class
// with a fixed-step semi-explicit (symplectic) Euler step of SimOptions::physics_dt; one Force
// computes, at every physics step, the joint PD (torque and speed-torque limits), joint
// friction and limit stops, ground contact of feet, knees and trunk corners (Hunt-Crossley
// normal force; friction with an elastic stick phase, so a standing robot does not creep), and
// pushes. See sim/world/README.md for the models and their ranges.
//
// Thread-safety: a World is not thread-safe; use one per thread. Worlds share nothing.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "proto/joints.h"
#include "proto/leg_kinematics.h"
#include "proto/observation.h"
#include "proto/robot.h"
#include "proto/robot.pb.h"
#include "sim/world/params.h"

namespace morphd::sim {

struct EpisodeConfig {
  proto::RobotDescription robot;   // from sim/robots/<name>.txtpb
  double slope_deg = 0.0;          // incline about the world y axis; + = uphill walking +x
  uint64_t seed = 0;
  bool randomize = false;          // draw DomainRandomization from the ranges, seeded
  DomainRandomization fixed;       // used when randomize == false
  RandomizationRanges ranges;      // used when randomize == true
  SimOptions options;
};

struct SensorReading {             // at one control tick (50 Hz)
  double time = 0;                 // s since reset
  obs::StepState step;             // projected gravity (trunk), gyro, velocity estimate, joint vel, joint pos - default
  JointArray q{}, qd{};            // absolute joint angles (rad) and velocities (rad/s)
  JointArray tau{};                // applied motor torque (N m) at the last physics step
  Eigen::Vector3d base_pos_world = Eigen::Vector3d::Zero();  // m, trunk origin
  Eigen::Quaterniond base_quat = Eigen::Quaterniond::Identity();  // trunk orientation in world
  Eigen::Vector3d base_lin_vel_body = Eigen::Vector3d::Zero();   // m/s, trunk frame (truth)
  Eigen::Vector3d base_ang_vel_body = Eigen::Vector3d::Zero();   // rad/s, trunk frame (truth)
  Eigen::Vector3d base_lin_vel_world = Eigen::Vector3d::Zero();  // m/s
  Eigen::Vector3d rpy = Eigen::Vector3d::Zero();  // roll, pitch, yaw (rad), world, ZYX order
  double base_height = 0;          // m, trunk origin above the terrain surface (along normal)
  std::array<bool, 4> foot_contact{};              // legs FL, FR, RL, RR
  std::array<Eigen::Vector3d, 4> foot_force_world; // N
  std::array<Eigen::Vector3d, 4> foot_pos_world;   // m, sphere centres
  bool fallen = false;             // trunk/knee contact, tilt or height out of bounds
  std::string fall_reason;         // "trunk contact", "knee contact FL", "tilt 1.2 rad", ...
};

// World positions of one leg's joints for drawing: abduction axis, hip joint, knee, foot centre.
struct LegPoints {
  std::array<Eigen::Vector3d, 4> p;  // m, world
};

class RobotSystem;  // the Simbody system (sim/world/robot_system.h, compiled as C++17)

class World {                      // one simulated robot on one terrain; not thread-safe
 public:
  // Builds the robot and resets to its default posture. Throws std::invalid_argument naming
  // the bad field for a robot description that fails validation or bad options.
  explicit World(const EpisodeConfig& config);
  ~World();
  World(const World&) = delete;
  World& operator=(const World&) = delete;

  // New episode: rebuilds the system (masses may change), draws the randomisation (seeded),
  // places the robot at its default posture with its feet on the terrain, settles nothing.
  SensorReading Reset(const EpisodeConfig& config);
  // Applies joint targets (rad, RELATIVE to the default posture, i.e. an action) for one
  // control period (20 ms), running joint PD with a zero-order hold at the physics rate.
  // Targets are clamped to the joint limits. Throws std::invalid_argument on a non-finite value.
  SensorReading Step(const obs::Action& action);
  // Same with absolute joint targets (rad), for controllers that think in absolute angles.
  SensorReading StepAbsolute(const JointArray& q_target);

  const SensorReading& reading() const { return reading_; }
  const DomainRandomization& randomization() const { return dr_; }
  const proto::RobotDescription& robot() const { return config_.robot; }
  const EpisodeConfig& config() const { return config_; }
  double control_dt() const { return config_.options.control_dt; }
  double physics_dt() const { return config_.options.physics_dt; }
  const JointArray& default_joint_angles() const { return q_default_; }

  // Overrides the description's PD gains for this episode (N m/rad, N m s/rad, per joint);
  // Reset() restores the description's. Throws std::invalid_argument on negative values.
  void SetPdGains(const JointArray& kp, const JointArray& kd);

  // Diagnostics for tests and rendering.
  double TotalEnergy() const;       // J: kinetic + gravity + stored spring energy
  double KineticEnergy() const;     // J
  std::array<LegPoints, 4> Legs() const;
  // Trunk box corners, world (m), for drawing.
  std::array<Eigen::Vector3d, 8> TrunkCorners() const;
  Eigen::Vector3d TerrainNormal() const { return normal_; }  // (3), world, unit
  int64_t physics_steps() const { return physics_steps_; }
  // Pushes applied so far this episode: start time (s) and force (N, world).
  struct Push { double start; Eigen::Vector3d force; };
  const std::vector<Push>& pushes() const { return pushes_; }

 private:
  void Build();
  void PlaceAtDefault();
  void PhysicsStep();
  void UpdatePush();
  void FillReading();

  EpisodeConfig config_;
  DomainRandomization dr_;
  JointArray q_default_{};
  JointArray lower_{}, upper_{};
  Eigen::Vector3d normal_ = Eigen::Vector3d::UnitZ();  // (3) terrain normal, world
  std::unique_ptr<RobotSystem> sys_;
  std::optional<kin::TrunkVelocityEstimator> velocity_;  // the observation's estimate (layout 3)
  SensorReading reading_;
  uint64_t rng_state_ = 0;          // push directions and timing, seeded per episode
  double next_push_ = 0, push_end_ = 0;
  std::vector<Push> pushes_;
  int64_t physics_steps_ = 0;
  bool trunk_touched_ = false;      // within the current control tick
  int knee_touched_ = -1;           // leg whose knee touched in the current tick, or -1
};

// Finds sim/robots/<name>.txtpb (searching $MORPHD_ROBOTS_DIR, ./sim/robots, then the source
// tree this binary was built from) and loads it. Throws ConfigError if absent or invalid.
proto::RobotDescription LoadRobot(const std::string& name);
// The names of the shipped robots: {"go1", "stoch4", "stoch5"}.
std::vector<std::string> RobotNames();

// Hunt-Crossley dissipation c (s/m) whose coefficient of restitution at a 1 m/s impact is `e`
// (computed by integrating the 1-D contact; e is a function of c * v only). Values of e below
// what `c_max` reaches return c_max.
double DissipationForRestitution(double e, double c_max);
// The coefficient of restitution of a Hunt-Crossley contact with dissipation c at speed v.
double RestitutionOfDissipation(double c, double v);

// Draws a randomisation from `ranges` for `robot` with a seeded generator (deterministic).
DomainRandomization DrawRandomization(const RandomizationRanges& ranges,
                                      const proto::RobotDescription& robot, uint64_t seed);

}  // namespace morphd::sim
