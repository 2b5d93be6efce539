// `morphd sim-robot`: a simulated Go1 or Stoch 5 behind its real robot's UDP wire.
#pragma once

#include <vector>

#include "proto/cli.h"

namespace morphd::sim {

std::vector<cli::Verb> BridgeVerbs();

}  // namespace morphd::sim
