// `morphd bench sim`: real-time factor per robot on one core (the World is single-threaded),
// standing and trotting (the open-loop trot of motions.h), at the fast fixed step, beside a
// baseline measured in the same run: the same model at a 10x smaller fixed step, which is also
// the accuracy reference for a standing robot's creep on a 15 degree slope.
#pragma once

#include <string>
#include <vector>

namespace morphd::sim {

// The verb body: parses SimBenchConfig flags (proto/sim.proto), prints the JSON report, writes
// it to --json when given. Returns 0, 1 on failure, 2 on bad usage.
int RunSimBench(const std::vector<std::string>& args);

}  // namespace morphd::sim
