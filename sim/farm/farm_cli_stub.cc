// `morphd farm` in a build without sim/world: says why it cannot run.
#include <cstdio>

#include "sim/farm/farm_cli.h"

namespace morphd::farm {

int RunFarmVerb(const std::vector<std::string>&) {
  std::fprintf(stderr, "morphd farm: this build has no simulated world (sim/world); the farm needs it\n");
  return 1;
}

}  // namespace morphd::farm
