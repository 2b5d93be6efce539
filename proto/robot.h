// Helpers on the one robot description type (proto/robot.proto): loading and validating a
// description file, the policy's profile vector, per-joint defaults and limits in the joint
// order of proto/joints.h. Pure functions; no allocation beyond the returned values.
#pragma once

#include <array>
#include <string>

#include "proto/joints.h"
#include "proto/observation.h"
#include "proto/robot.pb.h"

namespace morphd {

using JointArray = std::array<double, kNumJoints>;

// Reads sim/robots/<name>.txtpb style files; validates. Throws ConfigError naming the field.
proto::RobotDescription LoadRobotDescription(const std::string& path);

// Returns "" when `d` is complete and physically plausible, else what is wrong
// ("profile.base_mass must be in (0, 500] kg, got -1").
std::string ValidateRobotDescription(const proto::RobotDescription& d);
// Same for a bare profile (the wire protocol's hello carries only the profile).
std::string ValidateRobotProfile(const proto::RobotProfile& p);

// The nine Table I values in the order the policy reads them.
std::array<float, obs::kProfileDim> ProfileVector(const proto::RobotProfile& p);

// Default standing posture, rad, per joint (right legs mirror the abduction angle).
JointArray DefaultJointAngles(const proto::RobotDescription& d);
// Joint position limits, rad, per joint (right legs mirror abduction limits).
JointArray JointLower(const proto::RobotDescription& d);
JointArray JointUpper(const proto::RobotDescription& d);
JointArray JointEffort(const proto::RobotDescription& d);    // N m
JointArray JointVelocity(const proto::RobotDescription& d);  // rad/s
JointArray JointKp(const proto::RobotDescription& d);
JointArray JointKd(const proto::RobotDescription& d);

}  // namespace morphd
