// Plain parameter structs of the simulated world, shared by World (world.h) and the Simbody
// system (robot_system.h). Kept free of C++20-only headers: Simbody 3.7's headers do not compile
// as C++20 (ambiguous rewritten operator== on its index types), so the code that includes them
// is built as C++17 and sees only this header, proto/joints.h and the generated robot.pb.h.
#pragma once

#include <Eigen/Core>
#include <array>

#include "proto/joints.h"

namespace morphd {
using JointArray = std::array<double, kNumJoints>;  // same alias as proto/robot.h
}  // namespace morphd

namespace morphd::sim {

struct DomainRandomization {   // per-episode values actually used, recorded with the episode
  double ground_friction = 0.9;  // static coefficient (dynamic = kDynamicFrictionRatio * this)
  double joint_friction = 0.1;   // N m, Coulomb, every joint
  double restitution = 0.0;      // foot-ground coefficient of restitution at 1 m/s impact
  double added_base_mass = 0.0;  // kg, added to the trunk (may be negative, > -base mass / 2)
  Eigen::Vector3d com_offset = Eigen::Vector3d::Zero();  // m, trunk frame, (3)
  double push_magnitude = 0.0, push_duration = 0.0, push_interval = 0.0;  // N, s, s (0 = none)
};

// Dynamic / static friction ratio (the prototype's 0.8 / 0.9).
inline constexpr double kDynamicFrictionRatio = 0.8 / 0.9;

// The ranges DomainRandomization is drawn from (uniform) when EpisodeConfig::randomize is set.
struct RandomizationRanges {
  double ground_friction_min = 0.4, ground_friction_max = 1.0;  // see README: why not 0
  double joint_friction_min = 0.1, joint_friction_max = 3.0;    // N m (the paper's range)
  double restitution_min = 0.0, restitution_max = 0.4;          // (the paper's range)
  double added_mass_min = -0.1, added_mass_max = 0.2;           // fraction of base mass
  double com_offset_max_x = 0.05;   // fraction of body length, +- (uniform)
  double com_offset_max_y = 0.05;   // fraction of body width, +-
  double com_offset_max_z = 0.02;   // m, +-
  double push_probability = 0.5;    // episodes with pushes; the rest get none
  double push_max_accel = 2.0;      // m/s^2: magnitude drawn in [0.2, 1] x this x total mass
  double push_duration_min = 0.05, push_duration_max = 0.25;  // s
  double push_interval_min = 2.0, push_interval_max = 5.0;    // s between push starts
};

// Numerical and contact settings of the physics (defaults are the measured good ones).
struct SimOptions {
  double physics_dt = 0.0005;      // s, fixed step; PD runs at this rate (2 kHz)
  double control_dt = 0.02;        // s, one Step() (50 Hz); a multiple of physics_dt
  double max_dissipation = 4.0;    // s/m, Hunt-Crossley c cap (stability of the explicit step)
  double stick_length = 0.001;     // m, tangential stick deflection at which a contact slips
  double stick_damping_speed = 0.05;  // m/s, friction damping = normal force / this (capped)
  double fall_tilt = 1.0;          // rad, trunk z axis vs terrain normal beyond which: fallen
  double fall_height_fraction = 0.35;  // fallen when trunk height < this x standing_height
  double drop_height = 0.0;        // m, extra clearance of the feet at reset (tests drop it)
};

}  // namespace morphd::sim
