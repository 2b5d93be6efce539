// The compute roofline of `morphd bench server` (server_bench.cc), also used by `morphd report`.
#pragma once

#include <vector>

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

// Actions/s of `rows` rows begun and stepped together until done, for about `seconds`.
double BatchedActionsPerS(const models::Policy& policy, const models::SampleOptions& base, int rows,
                          double seconds);

// The roofline under the server's deadline: a row's reply takes every step of the batch it is
// in, so a batch of b rows is only usable when one action of all b (`action_ms`, begun and
// stepped together) fits the deadline. For each b in 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64
// (<= max_rows): robots = b / action_ms / 50 Hz; the deadline roofline is the largest robots of
// a b whose action_ms <= deadline_ms (no queueing, no safety margin: a ceiling no scheduler
// reaches). 0 robots when not even one row fits.
struct DeadlinePoint {
  int rows = 0;
  double action_ms = 0;
  double robots = 0;
};
struct DeadlineRoofline {
  std::vector<DeadlinePoint> points;
  double robots = 0;
  int rows = 0;
};
// The choice alone: the point of largest robots among those with action_ms <= deadline_ms.
DeadlineRoofline PickDeadlineRoofline(std::vector<DeadlinePoint> points, double deadline_ms);
DeadlineRoofline MeasureDeadlineRoofline(const models::Policy& policy,
                                         const models::SampleOptions& base, int max_rows,
                                         double deadline_ms, double seconds_per_size);

}  // namespace morphd::app
