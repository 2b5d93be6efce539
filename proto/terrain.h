// The terrain a slope counts as: the one rule behind the expert config's overrides
// (proto/expert.proto ExpertOverride.terrain: "slope" is |slope| >= kSlopedDeg) and the dataset's
// terrain cells (`morphd dataset`, `--exclude robot:gait:terrain`; models/cli.h).
#pragma once

#include <cmath>

namespace morphd {

constexpr double kSlopedDeg = 5.0;  // degrees; below it, flat ground

enum class Terrain { kFlat, kUphill, kDownhill };

// Positive slopes climb (the simulator's and the collector's sign).
inline Terrain TerrainOf(double slope_deg) {
  if (std::abs(slope_deg) < kSlopedDeg) return Terrain::kFlat;
  return slope_deg > 0 ? Terrain::kUphill : Terrain::kDownhill;
}

inline const char* TerrainName(Terrain t) {
  switch (t) {
    case Terrain::kUphill: return "uphill";
    case Terrain::kDownhill: return "downhill";
    case Terrain::kFlat: break;
  }
  return "flat";
}

}  // namespace morphd
