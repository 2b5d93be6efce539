// Gait commands in the Walk These Ways parameterisation the paper uses:
// theta = (phase, offset, bound); foot phases from a clock g in [0, 1):
//   FL = g + phase + offset + bound, FR = g + offset, RL = g + bound, RR = g + phase (mod 1).
#pragma once

#include <array>
#include <optional>
#include <string_view>

namespace morphd {

enum class Gait : int { kTrot = 0, kPronk = 1, kBound = 2, kPace = 3 };
inline constexpr int kNumGaits = 4;
inline constexpr std::array<std::string_view, kNumGaits> kGaitNames = {"trot", "pronk", "bound",
                                                                       "pace"};

// theta for a named gait.
constexpr std::array<float, 3> GaitTheta(Gait g) {
  switch (g) {
    case Gait::kTrot: return {0.5f, 0.f, 0.f};
    case Gait::kPronk: return {0.f, 0.f, 0.f};
    case Gait::kBound: return {0.f, 0.5f, 0.f};
    case Gait::kPace: return {0.f, 0.f, 0.5f};
  }
  return {0.f, 0.f, 0.f};
}

inline std::optional<Gait> GaitFromName(std::string_view name) {
  for (int i = 0; i < kNumGaits; ++i)
    if (kGaitNames[i] == name) return static_cast<Gait>(i);
  return std::nullopt;
}

inline std::string_view GaitName(Gait g) { return kGaitNames[static_cast<int>(g)]; }

// Per-leg phase offsets (legs FL, FR, RL, RR) for theta, each in [0, 1).
inline std::array<double, 4> LegPhaseOffsets(const std::array<float, 3>& theta) {
  auto wrap = [](double x) { x -= static_cast<long>(x); return x < 0 ? x + 1.0 : x; };
  const double phase = theta[0], offset = theta[1], bound = theta[2];
  return {wrap(phase + offset + bound), wrap(offset), wrap(bound), wrap(phase)};
}

}  // namespace morphd
