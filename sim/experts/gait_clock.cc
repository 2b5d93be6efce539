#include "sim/experts/gait_clock.h"

#include <cmath>

namespace morphd::experts {
namespace {
double Wrap(double x) {
  x -= std::floor(x);
  return x >= 1.0 ? 0.0 : x;
}
}  // namespace

LegPhase PhaseOf(double phase, double duty) {
  LegPhase p;
  p.phase = Wrap(phase);
  p.stance = p.phase < duty;
  p.progress = p.stance ? p.phase / duty : (p.phase - duty) / (1.0 - duty);
  return p;
}

GaitClock::GaitClock(const std::array<float, 3>& theta, double frequency_hz, double duty) {
  SetGait(theta, frequency_hz, duty);
}

void GaitClock::SetGait(const std::array<float, 3>& theta, double frequency_hz, double duty) {
  offsets_ = LegPhaseOffsets(theta);
  frequency_ = frequency_hz;
  duty_ = duty;
}

void GaitClock::Advance(double dt) { g_ = Wrap(g_ + dt * frequency_); }

std::array<LegPhase, kNumLegs> GaitClock::Legs(double lead_s) const {
  std::array<LegPhase, kNumLegs> out;
  for (int i = 0; i < kNumLegs; ++i)
    out[i] = PhaseOf(g_ + lead_s * frequency_ + offsets_[i], duty_);
  return out;
}

}  // namespace morphd::experts
