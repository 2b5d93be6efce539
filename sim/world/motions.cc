#include "sim/world/motions.h"

#include <cmath>

namespace morphd::sim {

std::optional<Motion> MotionFromName(std::string_view name) {
  if (name == "stand") return Motion::kStand;
  if (name == "trot") return Motion::kTrot;
  return std::nullopt;
}

JointArray MotionTargets(Motion m, const World& world, double t) {
  JointArray q = world.default_joint_angles();
  if (m == Motion::kStand) return q;
  constexpr double kFreq = 2.5, kHipAmp = 0.25, kKneeLift = 0.6, kTwoPi = 6.283185307179586;
  for (int leg = 0; leg < kNumLegs; ++leg) {
    const double phase = (leg == 0 || leg == 3) ? 0.0 : 0.5;
    const double s = kTwoPi * (kFreq * t + phase);
    // Swing (first half): foot moves forward (hip angle decreases) while the knee lifts.
    q[JointIndex(leg, 1)] += -kHipAmp * std::sin(s - kTwoPi / 4);
    const double lift = std::sin(s);
    if (lift > 0) q[JointIndex(leg, 2)] -= kKneeLift * lift;
  }
  return q;
}

}  // namespace morphd::sim
