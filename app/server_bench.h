// The compute roofline of `morphd bench server` (server_bench.cc), also used by `morphd report`.
#pragma once

#include "models/policy.h"

namespace morphd::app {

struct Roofline {
  double batched_actions_per_s = 0;  // `rows` rows begun and stepped together
  double single_actions_per_s = 0;   // one row at a time (1 / time per action)
};

// Measures `policy` with the sampler options `base` for about `seconds` each way, in this
// thread, with the same models:: calls the server's scheduler makes.
Roofline MeasureRoofline(const models::Policy& policy, const models::SampleOptions& base,
                         int rows, double seconds);

}  // namespace morphd::app
