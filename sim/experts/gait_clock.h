// The gait clock and schedule of Walk These Ways (proto/gait.h): a clock g in [0, 1) advanced
// by dt * frequency; leg i's phase is g + LegPhaseOffsets(theta)[i] (mod 1); a leg is in stance
// for phase < duty, in swing after. Value type; not thread-safe (one per controller).
#pragma once

#include <array>

#include "proto/gait.h"
#include "proto/joints.h"

namespace morphd::experts {

struct LegPhase {
  double phase = 0;        // in [0, 1)
  bool stance = true;      // phase < duty
  double progress = 0;     // in [0, 1): through the stance, or through the swing
};

// Leg `phase` in [0, 1) for `duty`: stance when phase < duty.
LegPhase PhaseOf(double phase, double duty);

class GaitClock {
 public:
  GaitClock() = default;
  GaitClock(const std::array<float, 3>& theta, double frequency_hz, double duty = 0.5);

  // Sets the gait (keeps the clock value, so a gait change is continuous in time).
  void SetGait(const std::array<float, 3>& theta, double frequency_hz, double duty = 0.5);
  void Reset(double g = 0.0) { g_ = g; }
  // Advances the clock by dt seconds.
  void Advance(double dt);

  double value() const { return g_; }
  double frequency() const { return frequency_; }
  double duty() const { return duty_; }
  const std::array<double, kNumLegs>& offsets() const { return offsets_; }
  // Leg phases at clock value g() + lead_s * frequency (lead_s may be 0).
  std::array<LegPhase, kNumLegs> Legs(double lead_s = 0.0) const;

 private:
  double g_ = 0.0;
  double frequency_ = 3.0;
  double duty_ = 0.5;
  std::array<double, kNumLegs> offsets_{};
};

}  // namespace morphd::experts
