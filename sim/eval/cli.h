// `morphd eval` (the figures table) and `morphd plot` (SVG plots of one episode).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "proto/cli.h"
#include "sim/eval/table.h"

namespace morphd::eval {

std::vector<cli::Verb> EvalVerbs();

// Controllers by name for eval and plot: "expert" (with an optional ExpertConfig text file).
// Throws ConfigError for an unknown name. Other modules add theirs here.
ControllerFactory MakeControllerFactory(const std::string& name, const std::string& expert_config);
FrequencyFn MakeFrequencyFn(const std::string& expert_config);

}  // namespace morphd::eval
