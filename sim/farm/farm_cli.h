// `morphd farm`: runs sim/farm/farm.h from a text-format FarmConfig (--config) and
// --dotted.flags; prints the human summary, writes JSON (--json) and SVG plots (--plots).
#pragma once

#include <string>
#include <vector>

#include "proto/cli.h"

namespace morphd::farm {

int RunFarmVerb(const std::vector<std::string>& args);

// The `farm` verb, for app/verbs.cc.
std::vector<cli::Verb> FarmVerbs();

}  // namespace morphd::farm
