// The models/ verbs of the `morphd` CLI (`morphd train`) and its bench target
// (`morphd bench policy`). app/verbs.cc lists them.
#pragma once

#include <cstdint>
#include <string>
#include <tuple>
#include <vector>

#include "proto/cli.h"

namespace morphd::models {

std::vector<cli::Verb> ModelVerbs();    // train
std::vector<cli::Verb> ModelBenches();  // policy

// One robot x gait cell of a dataset that `morphd train --exclude` leaves out.
struct ExcludedCell {
  std::string robot;  // as the dataset tags it: go1, stoch4, stoch5
  uint32_t gait = 0;  // morphd::Gait value
  std::string name() const;  // "stoch4:trot"
  bool operator==(const ExcludedCell& o) const { return robot == o.robot && gait == o.gait; }
  bool operator<(const ExcludedCell& o) const {
    return std::tie(robot, gait) < std::tie(o.robot, o.gait);
  }
};
// "stoch4:trot,go1:pace" -> its cells. Throws ConfigError naming the item that is not
// robot:gait, an unknown gait, or a cell given twice. The robot names are checked against the
// dataset when it is read (the verb refuses a robot the dataset does not have).
std::vector<ExcludedCell> ParseExclude(const std::string& list);

// `morphd bench policy [--json FILE] [--quick]` (models/bench.cc).
int RunPolicyBench(const std::vector<std::string>& args);

}  // namespace morphd::models
