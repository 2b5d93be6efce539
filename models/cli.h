// The models/ verbs of the `morphd` CLI (`morphd train`) and its bench target
// (`morphd bench policy`). app/verbs.cc lists them.
#pragma once

#include <cstdint>
#include <string>
#include <tuple>
#include <vector>

#include "proto/cli.h"

namespace morphd::models {

std::vector<cli::Verb> ModelVerbs();    // train, dataset
std::vector<cli::Verb> ModelBenches();  // policy

// One robot x gait cell of a dataset (optionally one terrain of it) that `morphd train
// --exclude` and `morphd dataset --exclude` leave out.
struct ExcludedCell {
  std::string robot;  // as the dataset tags it: go1, stoch4, stoch5
  uint32_t gait = 0;  // morphd::Gait value
  // "" (every sample of the cell), "flat" (|slope| < 5 degrees), "slope" (|slope| >= 5, the
  // expert config's terrain rule), "uphill" (slope >= 5) or "downhill" (slope <= -5).
  std::string terrain;
  std::string name() const;  // "stoch4:trot", "stoch4:pace:uphill"
  bool Matches(const std::string& sample_robot, uint32_t sample_gait, float slope_deg) const;
  bool operator==(const ExcludedCell& o) const {
    return robot == o.robot && gait == o.gait && terrain == o.terrain;
  }
  bool operator<(const ExcludedCell& o) const {
    return std::tie(robot, gait, terrain) < std::tie(o.robot, o.gait, o.terrain);
  }
};
// "stoch4:trot,go1:pace:uphill" -> its cells. Throws ConfigError naming the item that is not
// robot:gait[:terrain], an unknown gait or terrain, or a cell given twice. The robot names are
// checked against the dataset when it is read (the verbs refuse a robot the dataset does not
// have, and a cell with no samples).
std::vector<ExcludedCell> ParseExclude(const std::string& list);

// `morphd bench policy [--json FILE] [--quick]` (models/bench.cc).
int RunPolicyBench(const std::vector<std::string>& args);

}  // namespace morphd::models
