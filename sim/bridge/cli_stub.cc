// `morphd sim-robot` in a tree without sim/world: the verb exists and says why it cannot run.
#include <cstdio>

#include "sim/bridge/cli.h"

namespace morphd::sim {

std::vector<cli::Verb> BridgeVerbs() {
  return {{"sim-robot", "run a simulated Go1 or Stoch 5 behind its real low-level UDP wire",
           [](const std::vector<std::string>&) {
             std::fprintf(stderr, "morphd sim-robot: this build has no sim/world (Simbody "
                                  "world), so there is no simulated robot to run\n");
             return 1;
           }}};
}

}  // namespace morphd::sim
