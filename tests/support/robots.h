// Robot descriptions for tests that must not depend on files: a Go1-like description with
// Table I lengths (the shipped sim/robots/go1.txtpb uses the URDF's link lengths).
#pragma once

#include "proto/robot.pb.h"
#include "proto/textproto.h"

namespace morphd::testing {

inline proto::RobotDescription Go1Description() {
  proto::RobotDescription d;
  ParseTextProto(R"pb(
    name: "go1"
    profile { body_length: 0.40 body_width: 0.13 abduction_length: 0.08 thigh_length: 0.23
              shank_length: 0.24 base_mass: 4.8 abduction_mass: 0.51 thigh_mass: 0.89
              shank_mass: 0.16 }
    foot_radius: 0.02
    abduction { lower: -0.803 upper: 0.803 effort: 23.7 velocity: 30.1 default_angle: 0.1 kp: 80 kd: 2 }
    hip { lower: -1.047 upper: 4.189 effort: 23.7 velocity: 30.1 default_angle: 0.8 kp: 80 kd: 2 }
    rear_hip_default_angle: 1.0
    knee { lower: -2.697 upper: -0.916 effort: 35.55 velocity: 20.06 default_angle: -1.5 kp: 80 kd: 2 }
  )pb", "go1", &d);
  return d;
}

}  // namespace morphd::testing
