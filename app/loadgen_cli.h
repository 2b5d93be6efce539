// The load generator's verbs of the `morphd` binary: `morphd loadgen` (open-loop load against a running
// server, with a sweep mode that prints the latency-vs-robots curve and its knee) and the
// `morphd bench server` target (capacity of an in-process server beside its baselines).
#pragma once

#include <vector>

#include "proto/cli.h"

namespace morphd::app {

std::vector<cli::Verb> LoadgenVerbs();   // loadgen (app/loadgen_cli.cc)
std::vector<cli::Verb> ServerBenches();  // bench server (app/server_bench.cc)

}  // namespace morphd::app
