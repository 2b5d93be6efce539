// The models/ verbs of the `morphd` CLI (`morphd train`) and its bench target
// (`morphd bench policy`). app/verbs.cc lists them.
#pragma once

#include <vector>

#include "proto/cli.h"

namespace morphd::models {

std::vector<cli::Verb> ModelVerbs();    // train
std::vector<cli::Verb> ModelBenches();  // policy

// `morphd bench policy [--json FILE] [--quick]` (models/bench.cc).
int RunPolicyBench(const std::vector<std::string>& args);

}  // namespace morphd::models
