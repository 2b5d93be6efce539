// The ladder of `morphd bench server` (server_bench.cc): one sampler's batched server and the
// same server with batching off, both up at once, driven by the open-loop load generator over
// an ascending robot count; failing tries re-measured by the retry rule, the knees narrowed by
// bisection, and the curves (every try, with the scheduler's decisions during it) as JSON.
#pragma once

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "loadgen/loadgen.h"
#include "models/policy.h"
#include "proto/results.pb.h"
#include "proto/server.pb.h"
#include "server/scheduler.h"

namespace morphd::app {

// One server's capacity curve: every try, sorted by robot count, and the capacities read off it.
struct Curve {
  std::vector<loadgen::LoadgenResult> points;
  std::vector<int> attempts;  // per point: 0 first try, 1.. re-measurements
  std::vector<bool> stalls;   // per point: a failing try marked host_stall
  std::vector<bool> strict;   // per point: measured by the strict ladder (or its bisection)
  // per point: what the server's scheduler decided during it (the counts' growth over the try)
  std::vector<server::Scheduler::Decisions> decisions;
  int retries = 0;
  int host_stalls = 0;
  int capacity = 0;       // full quality
  int capacity_any = 0;   // degraded answers count as served
  int capacity_strict = 0;  // full quality, and every smaller count too
  int capacity_server = 0;  // full quality, only server-caused misses count (every point)
};

// Where the bench's threads run: threads inherit the creating thread's CPU mask, so the main
// thread takes the servers' mask before the servers start (and for the roofline) and the load
// generator's before each RunLoad.
struct Pinning {
  bool on = false;
  cpu_set_t server{}, loadgen{};
  std::string note;
  void Apply(const cpu_set_t& set) const {
    if (on) pthread_setaffinity_np(pthread_self(), sizeof(cpu_set_t), &set);
  }
};

// "auto" (pins from 4 cpus), "on" or "off": the load generator on the last allowed cpu, the
// servers on the others; `note` says what was done.
Pinning MakePinning(const std::string& mode);

// What a try is re-measured for: a failing point (--retries), and a failing try during which
// the load generator missed its own schedule (send lag p99 above host_stall_us).
struct RetryRule {
  int retries = 0;
  double host_stall_us = 0;  // 0: off
  int stall_retries = 0;
};

// How long one ladder point is measured: `seconds`, stretched at low robot counts until the
// point sends at least `min_requests` requests (robots x rate_hz per second; 0 = no minimum).
struct PointLength {
  double seconds = 3;
  int min_requests = 0;
  double Seconds(int robots, double rate_hz) const {
    const double per_s = robots * rate_hz;
    return per_s > 0 ? std::max(seconds, min_requests / per_s) : seconds;
  }
};

// The batched server (`max_batch`, `threads`) and the unbatched one, measured over `ladder`
// (see server_bench_ladder.cc); `key` labels the progress lines.
std::pair<Curve, Curve> RunPair(const proto::ServeConfig& base_config,
                                std::shared_ptr<const models::Policy> policy, int max_batch,
                                int threads, const std::vector<int>& ladder,
                                const PointLength& length, const RetryRule& rule, int bisect, int patience,
                                const Pinning& pin, const std::string& key, bool keep_awake);

// The curve as the JSON's ServerBenchCurve (every try, its decisions, the capacities).
proto::ServerBenchCurve CurveMessage(const Curve& c);

}  // namespace morphd::app
