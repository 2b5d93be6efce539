// Every verb of the `morphd` binary, in the order `morphd --help` lists them.
#pragma once

#include <vector>

#include "proto/cli.h"

namespace morphd::app {

std::vector<cli::Verb> AllVerbs();

}  // namespace morphd::app
