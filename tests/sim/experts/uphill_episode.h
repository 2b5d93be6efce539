// Test helper: one expert episode up the 15-degree slope at the command (vx 0.5 m/s).
#pragma once

#include <cstdint>
#include <string>

#include "proto/gait.h"
#include "sim/eval/runner.h"
#include "sim/world/world.h"

namespace morphd::experts {

// `seconds` long, the steady part its second half. seed 0: the fixed world; otherwise that
// seed's randomised world without pushes (as `morphd eval`).
inline eval::EpisodeSpec UphillSpec(const std::string& robot, Gait gait, double seconds,
                                    uint64_t seed = 0) {
  eval::EpisodeSpec spec;
  spec.world.robot = sim::LoadRobot(robot);
  spec.world.slope_deg = 15;
  if (seed != 0) {
    spec.world.randomize = true;
    spec.world.ranges.push_probability = 0.0;
    spec.world.seed = seed;
  }
  spec.duration_s = seconds;
  spec.metrics.steady_after_s = seconds / 2;
  eval::CommandSegment seg;
  seg.command.velocity = {0.5f, 0.f, 0.f};
  seg.command.gait = gait;
  seg.command.theta = GaitTheta(gait);
  spec.commands.push_back(seg);
  return spec;
}

}  // namespace morphd::experts
