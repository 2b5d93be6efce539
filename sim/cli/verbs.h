// Every verb of the `morphd` binary, in the order `morphd --help` lists them.
#pragma once

#include <vector>

#include "proto/cli.h"

namespace morphd::cli {

std::vector<Verb> AllVerbs();

}  // namespace morphd::cli
