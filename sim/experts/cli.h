// `morphd collect`: the expert dataset collector (collector.h).
#pragma once

#include <vector>

#include "proto/cli.h"

namespace morphd::experts {

std::vector<cli::Verb> ExpertVerbs();

}  // namespace morphd::experts
