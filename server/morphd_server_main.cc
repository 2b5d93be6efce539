// `morphd-server`: the policy server as its own binary, for the machines that serve robots. The
// same code and flags as `morphd serve` (server/cli.cc), without the simulator, the experts or
// the trainer linked in (the build checks it: cmake/MorphdHelpers.cmake, THIN).
#include <string>
#include <vector>

#include "server/cli.h"

int main(int argc, char** argv) {
  return morphd::server::RunServe(std::vector<std::string>(argv + 1, argv + argc));
}
