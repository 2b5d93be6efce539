// Shared helpers for the models tests: varied, plausible policy inputs.
#pragma once

#include "models/rng.h"
#include "proto/observation.h"

namespace morphd::models::testing {

// Go1 / Stoch 4 / Stoch 5 profiles (Table I), chosen by `robot` mod 3.
inline std::array<float, obs::kProfileDim> TableIProfile(int robot) {
  static const float p[3][9] = {{0.40f, 0.13f, 0.08f, 0.23f, 0.24f, 4.80f, 0.51f, 0.89f, 0.16f},
                                {0.54f, 0.20f, 0.12f, 0.30f, 0.35f, 9.75f, 0.94f, 2.49f, 0.38f},
                                {0.67f, 0.26f, 0.135f, 0.35f, 0.35f, 38.07f, 2.61f, 4.88f, 1.5f}};
  std::array<float, obs::kProfileDim> out{};
  for (int i = 0; i < 9; ++i) out[i] = p[robot % 3][i];
  return out;
}

inline obs::PolicyInput RandomInput(uint64_t seed, int robot = 0) {
  Rng rng(seed);
  obs::PolicyInput in;
  for (auto& v : in.history) v = static_cast<float>(0.5 * rng.Normal());
  in.profile = TableIProfile(robot);
  in.command = {static_cast<float>(rng.Uniform()), static_cast<float>(rng.Normal() * 0.2),
                static_cast<float>(rng.Normal() * 0.3)};
  in.gait = {0.5f, 0.f, 0.f};
  if (seed % 2) in.gait = {0.f, 0.5f, 0.f};
  return in;
}

}  // namespace morphd::models::testing
