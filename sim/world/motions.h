// Open-loop joint target generators for tests, benchmarks and `morphd sim`: standing at the
// default posture, and a simple trot (sinusoidal hip swing with knee lift, diagonal pairs in
// anti-phase). The trot is NOT a controller: it does not balance and will not track a speed;
// it exists to load the simulator with a realistic gait's contact pattern.
#pragma once

#include <optional>
#include <string_view>

#include "proto/robot.h"
#include "sim/world/world.h"

namespace morphd::sim {

enum class Motion { kStand, kTrot };

std::optional<Motion> MotionFromName(std::string_view name);

// Absolute joint targets (rad) at time t (s) for `world`'s robot.
// Trot: f = 2.5 Hz, hip +- 0.25 rad, knee bent a further 0.6 rad at the peak of swing; FL+RR
// in phase, FR+RL half a period later; swing in the first half of each leg's cycle.
JointArray MotionTargets(Motion m, const World& world, double t);

}  // namespace morphd::sim
