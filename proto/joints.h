// The one joint order and sign convention of morphd. Every part of the project (simulator,
// dataset, policy, wire protocol, clients) indexes joints this way; nothing redefines it.
//
// Legs:   0 FL (front left), 1 FR (front right), 2 RL (rear left), 3 RR (rear right).
// Joints: per leg, 0 abduction (about the trunk's +x axis), 1 hip flexion (about the thigh
//         frame's +y axis), 2 knee (about +y). Index = 3 * leg + joint.
// Signs are Unitree's: all zero = legs straight down; positive hip flexion swings the foot
// backward; the knee bends with negative angles; positive abduction moves a leg toward +y
// (left). Trunk frame: x forward, y left, z up.
#pragma once

#include <array>
#include <string_view>

namespace morphd {

inline constexpr int kNumLegs = 4;
inline constexpr int kJointsPerLeg = 3;
inline constexpr int kNumJoints = kNumLegs * kJointsPerLeg;

enum class Leg : int { kFL = 0, kFR = 1, kRL = 2, kRR = 3 };
enum class JointKind : int { kAbduction = 0, kHip = 1, kKnee = 2 };

constexpr int JointIndex(int leg, int kind) { return kJointsPerLeg * leg + kind; }
constexpr int JointIndex(Leg leg, JointKind kind) {
  return JointIndex(static_cast<int>(leg), static_cast<int>(kind));
}
constexpr bool IsLeftLeg(int leg) { return leg == 0 || leg == 2; }
constexpr bool IsFrontLeg(int leg) { return leg == 0 || leg == 1; }

inline constexpr std::array<std::string_view, kNumLegs> kLegNames = {"FL", "FR", "RL", "RR"};
inline constexpr std::array<std::string_view, kJointsPerLeg> kJointKindNames = {
    "abduction", "hip", "knee"};

}  // namespace morphd
