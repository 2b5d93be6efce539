// The simulator's verbs for the `morphd` binary: `morphd sim` (run, summarise, render one
// episode) and the `sim` target of `morphd bench` (real-time factors and accuracy).
#pragma once

#include <vector>

#include "proto/cli.h"

namespace morphd::sim {

std::vector<cli::Verb> SimVerbs();
std::vector<cli::Verb> SimBenches();

}  // namespace morphd::sim
