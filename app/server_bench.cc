// `morphd bench server`: the capacity of the policy server, beside its baselines, in one run.
//
// For each sampler (60-step DDPM, 10-step DDIM), `--runs` times (default 3): the compute
// roofline (batched sampler actions/s / 50, measured with the same models:: calls the scheduler
// makes, before and after the ladder), the batched server and the same server with batching
// off (max_batch 1), each driven by the open-loop load generator over real sockets on 127.0.0.1
// with an ascending robot count; each count is measured on one server and then the other, so
// that the machine's changing load hits both alike.
// Capacity = the largest measured robot count whose p99 round trip (from the intended send
// time) is <= 10 ms with < 0.1 % misses and < 0.1 % degraded replies (full quality);
// `capacity_robots_degraded_allowed` counts DEGRADED replies as served; `..._strict` also
// demands that every smaller count passed. The ladder stops after `--patience` (2) failing
// points in a row (degraded replies allowed); then `--bisect` points between the last
// full-quality pass and the first fail narrow the knee. A failing point is re-measured only with `--retries N`, and every
// try is in the JSON (`attempt`, `retries`). A failing try during which the load generator
// itself could not keep its schedule (send lag p99 > `--host_stall_ms`, default 2 ms: the host
// stalled the generator, so the try measured the host, not the server) is marked `host_stall`
// and re-measured up to `--stall_retries` (2) times; a point still failing after those fails. The JSON has every run, and the median and spread
// (`summary`); the top-level curve fields are the median run's.
// The load generator runs in the same process; with `--pin on` (or auto on >= 4 cpus) its
// threads run on the last core and the servers' threads (and the roofline) on the others.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "models/policy.h"
#include "proto/cli.pb.h"
#include "proto/json.h"
#include "proto/results.pb.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "server/cli.h"
#include "server/server.h"
#include "app/loadgen_cli.h"
#include "app/server_bench.h"
#include "app/server_bench_ladder.h"
#include "loadgen/loadgen.h"

namespace morphd::app {

using namespace loadgen;  // NOLINT: the bench drives the load generator

namespace {

using Clock = std::chrono::steady_clock;

}  // namespace

namespace {
// A level robot with a Go1-like profile: the rows every roofline measurement samples.
obs::PolicyInput BenchInput() {
  obs::PolicyInput in;
  for (int j = 0; j < obs::kHistoryLength; ++j) in.history[j * obs::kStepDim + 2] = -1.f;
  in.profile = {0.4f, 0.13f, 0.08f, 0.23f, 0.24f, 4.8f, 0.51f, 0.89f, 0.16f};
  return in;
}
}  // namespace

double BatchedActionsPerS(const models::Policy& policy, const models::SampleOptions& base, int rows,
                          double seconds) {
  const obs::PolicyInput in = BenchInput();
  models::Workspace ws(policy, rows);
  std::vector<int> ids(rows);
  for (int i = 0; i < rows; ++i) ids[i] = i;
  uint64_t actions = 0, seed = 1;
  const auto t0 = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - t0).count() < seconds) {
    for (int i = 0; i < rows; ++i) {
      auto o = base;
      o.seed = seed++;
      models::BeginRow(policy, ws, i, in, o);
    }
    while (models::RemainingSteps(ws, 0) > 0) models::StepRows(policy, ws, ids);
    std::array<float, 12> a;
    for (int i = 0; i < rows; ++i) models::ReadAction(policy, ws, i, a);
    actions += rows;
  }
  return actions / std::chrono::duration<double>(Clock::now() - t0).count();
}

DeadlineRoofline PickDeadlineRoofline(std::vector<DeadlinePoint> points, double deadline_ms) {
  DeadlineRoofline r;
  for (const DeadlinePoint& p : points)
    if (p.action_ms <= deadline_ms && p.robots > r.robots) {
      r.robots = p.robots;
      r.rows = p.rows;
    }
  r.points = std::move(points);
  return r;
}

DeadlineRoofline MeasureDeadlineRoofline(const models::Policy& policy,
                                         const models::SampleOptions& base, int max_rows,
                                         double deadline_ms, double seconds_per_size) {
  std::vector<DeadlinePoint> points;
  for (int b : {1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64}) {
    if (b > max_rows) break;
    DeadlinePoint p;
    p.rows = b;
    const double per_s = BatchedActionsPerS(policy, base, b, seconds_per_size);
    p.action_ms = 1000.0 * b / per_s;
    p.robots = per_s / 50;
    points.push_back(p);
  }
  return PickDeadlineRoofline(std::move(points), deadline_ms);
}

Roofline MeasureRoofline(const models::Policy& policy, const models::SampleOptions& base,
                         int rows, double seconds) {
  Roofline r;
  const obs::PolicyInput in = BenchInput();
  r.batched_actions_per_s = BatchedActionsPerS(policy, base, rows, seconds);
  {  // one row at a time
    models::Workspace ws(policy, 1);
    uint64_t actions = 0;
    std::array<float, 12> a;
    const auto t0 = Clock::now();
    while (std::chrono::duration<double>(Clock::now() - t0).count() < seconds) {
      auto o = base;
      o.seed = actions + 1;
      models::Sample(policy, ws, in, o, a);
      ++actions;
    }
    r.single_actions_per_s = actions / std::chrono::duration<double>(Clock::now() - t0).count();
  }
  return r;
}

namespace {

// The host's wake-up punctuality (proto HostJitter): one thread, 2 ms ticks, `seconds` long.
proto::HostJitter MeasureHostJitter(double seconds) {
  std::vector<double> late;
  const auto t0 = Clock::now();
  auto next = t0;
  const auto period = std::chrono::microseconds(2000);
  while (Clock::now() - t0 < std::chrono::duration<double>(seconds)) {
    next += period;
    std::this_thread::sleep_until(next);
    const auto now = Clock::now();
    late.push_back(std::chrono::duration<double, std::micro>(now - next).count());
    if (now > next + 25 * period) next = now;  // after a long stall, do not burst to catch up
  }
  proto::HostJitter j;
  j.set_seconds(seconds);
  j.set_wakeups(static_cast<double>(late.size()));
  if (late.empty()) return j;
  std::sort(late.begin(), late.end());
  auto q = [&](double p) { return late[std::min(late.size() - 1, static_cast<size_t>(p * late.size()))]; };
  j.set_p50_us(std::round(q(0.5)));
  j.set_p99_us(std::round(q(0.99)));
  j.set_p999_us(std::round(q(0.999)));
  j.set_max_us(std::round(late.back()));
  j.set_over_2ms(static_cast<double>(std::count_if(late.begin(), late.end(), [](double v) { return v > 2000; })));
  j.set_over_5ms(static_cast<double>(std::count_if(late.begin(), late.end(), [](double v) { return v > 5000; })));
  return j;
}

std::string LoadAverage() {
  std::ifstream f("/proc/loadavg");
  std::string a, b, c;
  if (!(f >> a >> b >> c)) return "unknown";
  return a + " " + b + " " + c;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  return n % 2 ? v[n / 2] : 0.5 * (v[n / 2 - 1] + v[n / 2]);
}

int RunServerBench(const std::vector<std::string>& argv) {
  const cli::VerbUsage usage{
      "bench server", "[--json out.json] [--seconds 4] [--max_robots 640] [--samplers ddpm,ddim]\n"
      "       [--max_batch 64] [--runs 3] [--retries 0] [--bisect 3] [--pin auto|on|off]\n"
      "       [--threads 1] [--patience 2] [--host_stall_ms 2] [--stall_retries 2]\n"
      "       [--jitter_s 10] [--warm_start_steps 0] [--late_shortening_stride 2]\n"
      "       [--min_requests 3000] [--shards 1]",
      "  Capacity of the policy server (robots at 50 Hz with p99 round trip <= 10 ms and\n"
      "  < 0.1 % misses, open-loop load from the intended send time) beside the same server\n"
      "  with batching off and the batched sampler's compute roofline, for 60-step DDPM and\n"
      "  10-step DDIM, --runs times (median and spread in `summary`). A point lasts --seconds,\n"
      "  or longer at low robot counts until it has sent --min_requests requests. Prints\n"
      "  progress to stderr and JSON to stdout.\n"};
  proto::BenchServerFlags flags;
  if (auto rc = cli::ParseVerbArgs(usage, argv, nullptr, &flags)) return *rc;
  if (!(flags.seconds() > 0 && flags.seconds() <= 600) || flags.max_robots() < 1 ||
      flags.max_batch() < 1)
    return cli::UsageError(usage, "--seconds must be in (0, 600], --max_robots and --max_batch >= 1");
  if (flags.runs() < 1 || flags.runs() > 20)
    return cli::UsageError(usage, "--runs must be in 1..20, got " + std::to_string(flags.runs()));
  if (flags.retries() < 0 || flags.retries() > 5)
    return cli::UsageError(usage, "--retries must be in 0..5, got " + std::to_string(flags.retries()));
  if (flags.bisect() < 0 || flags.bisect() > 8)
    return cli::UsageError(usage, "--bisect must be in 0..8, got " + std::to_string(flags.bisect()));
  if (flags.patience() < 1 || flags.patience() > 10)
    return cli::UsageError(usage, "--patience must be in 1..10, got " + std::to_string(flags.patience()));
  if (!(flags.host_stall_ms() >= 0 && flags.host_stall_ms() <= 1000))
    return cli::UsageError(usage, "--host_stall_ms must be in [0, 1000] (0 = off), got " +
                                      std::to_string(flags.host_stall_ms()));
  if (!(flags.jitter_s() >= 0 && flags.jitter_s() <= 600))
    return cli::UsageError(usage, "--jitter_s must be in [0, 600], got " + std::to_string(flags.jitter_s()));
  if (flags.stall_retries() < 0 || flags.stall_retries() > 5)
    return cli::UsageError(usage, "--stall_retries must be in 0..5, got " +
                                      std::to_string(flags.stall_retries()));
  if (flags.threads() < 1 || flags.threads() > 64)
    return cli::UsageError(usage, "--threads must be in 1..64, got " + std::to_string(flags.threads()));
  try {  // the server's own rule for scheduler.shards
    proto::SchedulerConfig probe;
    probe.set_shards(flags.shards());
    server::ResolveShards(probe);
  } catch (const ConfigError& e) {
    return cli::UsageError(usage, std::string("--shards: ") + e.what());
  }
  if (!(flags.late_shortening_stride() >= 1 && flags.late_shortening_stride() <= 60))
    return cli::UsageError(usage, "--late_shortening_stride must be in [1, 60], got " +
                                      std::to_string(flags.late_shortening_stride()));
  if (flags.min_requests() < 0 || flags.min_requests() > 1000000)
    return cli::UsageError(usage, "--min_requests must be in [0, 1000000], got " +
                                      std::to_string(flags.min_requests()));
  if (flags.pin() != "auto" && flags.pin() != "on" && flags.pin() != "off")
    return cli::UsageError(usage, "--pin must be auto, on or off, got '" + flags.pin() + "'");
  const std::string json_path = flags.json(), samplers = flags.samplers();
  const double seconds = flags.seconds();
  const PointLength length{seconds, flags.min_requests()};
  const int max_robots = flags.max_robots(), max_batch = flags.max_batch();
  const int runs = flags.runs();
  const Pinning pin = MakePinning(flags.pin());
  std::fprintf(stderr, "pinning: %s\n", pin.note.c_str());
  proto::LogConfig quiet;
  quiet.set_level("warn");
  log::Setup(quiet);
  proto::ServeConfig base;
  base.set_bind_address("127.0.0.1");
  base.set_tcp_port(0);
  base.set_udp_port(0);
  base.set_metrics_port(-1);
  base.set_credential("bench");
  base.set_max_sessions(100000);
  std::string model_path;
  std::shared_ptr<const models::Policy> policy;
  try {
    policy = server::LoadServePolicy(base, &model_path);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd bench server: %s\n", e.what());
    return 1;
  }
  std::vector<int> ladder;
  for (int n : {2, 4, 6, 8, 10, 12, 15, 18, 21, 25, 30, 35, 40, 45, 50, 55, 60, 65, 70, 80, 90,
                100, 120, 140, 160, 180, 200, 240, 280, 320, 360, 400, 480, 560, 640})
    if (n <= max_robots) ladder.push_back(n);
  auto num = [](double v) { return json::Significant(v, 6); };
  const auto bench_t0 = Clock::now();
  proto::ServerBench head;
  head.set_bench("server");
  head.set_cpus(static_cast<int>(std::thread::hardware_concurrency()));
  head.set_model(policy->identity());
  head.set_trained_model(!model_path.empty());
  head.set_seconds_per_point(seconds);
  head.set_min_requests_per_point(flags.min_requests());
  head.set_runs(runs);
  RetryRule rule;
  rule.retries = flags.retries();
  rule.host_stall_us = 1000 * flags.host_stall_ms();
  rule.stall_retries = flags.stall_retries();
  head.set_retries(flags.retries());
  head.set_host_stall_ms(flags.host_stall_ms());
  head.set_stall_retries(flags.stall_retries());
  head.set_loadgen_pinned(pin.on);
  head.set_pin_note(pin.note);
  head.set_keep_awake(flags.keep_awake());
  head.set_late_shortening_stride(flags.late_shortening_stride());
  head.set_load_before(LoadAverage());
  {
    char buf[32];
    const std::time_t t = std::time(nullptr);
    std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
    head.set_started_utc(buf);
  }
  if (flags.jitter_s() > 0) {
    pin.Apply(pin.loadgen);
    std::fprintf(stderr, "host wake-up jitter: %.0f s of 2 ms sleeps...\n", flags.jitter_s());
    *head.mutable_host_jitter() = MeasureHostJitter(flags.jitter_s());
    const auto& j = head.host_jitter();
    std::fprintf(stderr, "host wake-up jitter: p50 %.0f us, p99 %.0f, p999 %.0f, max %.0f; %.0f of %.0f over 2 ms, %.0f over 5 ms\n",
                 j.p50_us(), j.p99_us(), j.p999_us(), j.max_us(), j.over_2ms(), j.wakeups(), j.over_5ms());
    if (flags.keep_awake()) {
      const KeepAwake awake(true);
      *head.mutable_host_jitter_keep_awake() = MeasureHostJitter(flags.jitter_s());
      const auto& k = head.host_jitter_keep_awake();
      std::fprintf(stderr, "host wake-up jitter, CPUs kept awake (%d spinners): p50 %.0f us, p99 %.0f, p999 %.0f, max %.0f; %.0f of %.0f over 2 ms, %.0f over 5 ms\n",
                   awake.running(), k.p50_us(), k.p99_us(), k.p999_us(), k.max_us(), k.over_2ms(), k.wakeups(), k.over_5ms());
    }
    pin.Apply(pin.server);
  }
  proto::ServerBenchCriteria* criteria = head.mutable_criteria();
  criteria->set_p99_ms(10);
  criteria->set_max_miss_fraction(0.001);
  criteria->set_full_quality_max_degraded_fraction(0.001);
  criteria->set_rate_hz(50);
  criteria->set_server_deadline_ms(base.scheduler().deadline_ms());
  criteria->set_server_misses_rule(
      "capacity_robots_server_misses: as capacity_robots, but a reply late only outside the "
      "server (its queue_us + compute_us within the deadline the server granted) is not a miss; "
      "late replies over that deadline, lost, shed, refused and invalid ones still are");
  auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
  std::vector<std::pair<std::string, proto::ServerBenchSampler>> per_sampler;
  for (const std::string name : {"ddpm", "ddim"}) {
    if (samplers.find(name) == std::string::npos) continue;
    proto::ServeConfig cfg = base;
    cfg.mutable_scheduler()->set_sampler(name);
    cfg.mutable_scheduler()->set_steps(name == "ddpm" ? 0 : 10);
    cfg.mutable_scheduler()->set_warm_start_steps(flags.warm_start_steps());
    cfg.mutable_scheduler()->set_late_shortening_stride(flags.late_shortening_stride());
    cfg.mutable_scheduler()->set_shards(flags.shards());
    models::SampleOptions opts;
    try {
      opts = server::ResolveSampleOptions(cfg.scheduler(), *policy);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "morphd bench server: %s\n", e.what());
      return 1;
    }
    const std::string key =
        name + std::to_string(opts.steps) +
        (opts.warm_start_steps > 0 ? "_warm" + std::to_string(opts.warm_start_steps) : "");
    proto::ServerBenchSampler out;
    out.set_max_batch(max_batch);
    out.set_scheduler_threads(flags.threads());
    out.set_scheduler_shards(server::ResolveShards(cfg.scheduler()));
    std::vector<double> single;
    for (int run = 0; run < runs; ++run) {
      const auto run_t0 = Clock::now();
      proto::ServerBenchRun* rm = out.add_runs();
      rm->set_run(run);
      rm->set_load_before(LoadAverage());
      pin.Apply(pin.server);
      std::fprintf(stderr, "%s run %d/%d (load %s): measuring the compute roofline (%d rows)...\n",
                   key.c_str(), run + 1, runs, rm->load_before().c_str(), max_batch);
      const Roofline before = MeasureRoofline(*policy, opts, max_batch, 2.0);
      const double deadline_ms = base.scheduler().deadline_ms();
      const DeadlineRoofline dl = MeasureDeadlineRoofline(*policy, opts, max_batch, deadline_ms, 0.3);
      rm->set_roofline_deadline_robots(num(dl.robots));
      rm->set_roofline_deadline_rows(dl.rows);
      for (const DeadlinePoint& p : dl.points) {
        proto::DeadlineRooflinePoint* q = rm->add_roofline_deadline_curve();
        q->set_rows(p.rows);
        q->set_action_ms(num(p.action_ms));
        q->set_robots(num(p.robots));
      }
      std::fprintf(stderr, "%s run %d: deadline roofline %.1f robots (%d rows, every step of them "
                   "within %.0f ms)\n", key.c_str(), run + 1, dl.robots, dl.rows, deadline_ms);
      const auto [batched, unbatched] =
          RunPair(cfg, policy, max_batch, flags.threads(), ladder, length, rule, flags.bisect(),
                  flags.patience(), pin, key, flags.keep_awake());
      pin.Apply(pin.server);
      const Roofline after = MeasureRoofline(*policy, opts, max_batch, 2.0);
      // The machine's load drifts; the mean of before and after is the baseline.
      const double roof = 0.5 * (before.batched_actions_per_s + after.batched_actions_per_s) / 50;
      single.push_back(0.5 * (before.single_actions_per_s + after.single_actions_per_s) / 50);
      rm->set_roofline_robots(num(roof));
      rm->set_roofline_robots_before(num(before.batched_actions_per_s / 50));
      rm->set_roofline_robots_after(num(after.batched_actions_per_s / 50));
      *rm->mutable_batched() = CurveMessage(batched);
      *rm->mutable_unbatched() = CurveMessage(unbatched);
      rm->set_capacity_fraction_of_roofline(num(ratio(batched.capacity, roof)));
      rm->set_capacity_ratio_batched_to_unbatched(num(ratio(batched.capacity, unbatched.capacity)));
      rm->set_capacity_fraction_of_roofline_server_misses(num(ratio(batched.capacity_server, roof)));
      rm->set_capacity_fraction_of_deadline_roofline(num(ratio(batched.capacity, dl.robots)));
      rm->set_capacity_fraction_of_deadline_roofline_server_misses(
          num(ratio(batched.capacity_server, dl.robots)));
      rm->set_capacity_ratio_batched_to_unbatched_server_misses(
          num(ratio(batched.capacity_server, unbatched.capacity_server)));
      rm->set_load_after(LoadAverage());
      rm->set_wall_s(num(std::chrono::duration<double>(Clock::now() - run_t0).count()));
      std::fprintf(stderr,
                   "%s run %d: capacity %d robots batched (%d with degraded replies allowed), %d "
                   "unbatched (%.2fx); roofline %.1f (%.0f %%); load %s -> %s\n"
                   "%s run %d: server-caused misses only: %d robots batched (%.0f %% of roofline), "
                   "%d unbatched; of the deadline roofline: %.0f %% (every miss), %.0f %% (server "
                   "misses)\n",
                   key.c_str(), run + 1, batched.capacity, batched.capacity_any,
                   unbatched.capacity, ratio(batched.capacity, unbatched.capacity), roof,
                   100 * ratio(batched.capacity, roof), rm->load_before().c_str(),
                   rm->load_after().c_str(), key.c_str(), run + 1, batched.capacity_server,
                   100 * ratio(batched.capacity_server, roof), unbatched.capacity_server,
                   100 * ratio(batched.capacity, dl.robots), 100 * ratio(batched.capacity_server, dl.robots));
    }
    // Summary over the runs; the top-level fields are the median run's (by batched capacity).
    std::vector<double> cb, cu, ca, fr, rf, rt, sb, su, sf, dr, df, dfs;
    bool above = true, above_server = true;
    for (const auto& r : out.runs()) {
      dr.push_back(r.roofline_deadline_robots());
      df.push_back(r.capacity_fraction_of_deadline_roofline());
      dfs.push_back(r.capacity_fraction_of_deadline_roofline_server_misses());
      sb.push_back(r.batched().capacity_robots_server_misses());
      su.push_back(r.unbatched().capacity_robots_server_misses());
      sf.push_back(r.capacity_fraction_of_roofline_server_misses());
      above_server = above_server && r.batched().capacity_robots_server_misses() >
                                         r.unbatched().capacity_robots_server_misses();
      cb.push_back(r.batched().capacity_robots());
      cu.push_back(r.unbatched().capacity_robots());
      ca.push_back(r.batched().capacity_robots_degraded_allowed());
      fr.push_back(r.capacity_fraction_of_roofline());
      rf.push_back(r.roofline_robots());
      rt.push_back(r.capacity_ratio_batched_to_unbatched());
      above = above && r.batched().capacity_robots() > r.unbatched().capacity_robots();
    }
    proto::ServerBenchSummary* sm = out.mutable_summary();
    const auto spread = [&](const std::vector<double>& v) {
      const double m = Median(v);
      return m > 0 ? (*std::max_element(v.begin(), v.end()) - *std::min_element(v.begin(), v.end())) / m
                   : 0.0;
    };
    sm->set_runs(runs);
    sm->set_batched_capacity_median(num(Median(cb)));
    sm->set_batched_capacity_min(static_cast<int>(*std::min_element(cb.begin(), cb.end())));
    sm->set_batched_capacity_max(static_cast<int>(*std::max_element(cb.begin(), cb.end())));
    sm->set_batched_capacity_spread(num(spread(cb)));
    sm->set_unbatched_capacity_median(num(Median(cu)));
    sm->set_unbatched_capacity_min(static_cast<int>(*std::min_element(cu.begin(), cu.end())));
    sm->set_unbatched_capacity_max(static_cast<int>(*std::max_element(cu.begin(), cu.end())));
    sm->set_unbatched_capacity_spread(num(spread(cu)));
    sm->set_roofline_robots_median(num(Median(rf)));
    sm->set_fraction_of_roofline_median(num(Median(fr)));
    sm->set_fraction_of_roofline_min(num(*std::min_element(fr.begin(), fr.end())));
    sm->set_batched_above_unbatched_every_run(above);
    sm->set_batched_capacity_degraded_allowed_median(num(Median(ca)));
    sm->set_ratio_batched_to_unbatched_median(num(Median(rt)));
    sm->set_batched_capacity_server_misses_median(num(Median(sb)));
    sm->set_batched_capacity_server_misses_min(static_cast<int>(*std::min_element(sb.begin(), sb.end())));
    sm->set_batched_capacity_server_misses_max(static_cast<int>(*std::max_element(sb.begin(), sb.end())));
    sm->set_batched_capacity_server_misses_spread(num(spread(sb)));
    sm->set_unbatched_capacity_server_misses_median(num(Median(su)));
    sm->set_fraction_of_roofline_server_misses_median(num(Median(sf)));
    sm->set_batched_above_unbatched_every_run_server_misses(above_server);
    sm->set_roofline_deadline_robots_median(num(Median(dr)));
    sm->set_fraction_of_deadline_roofline_median(num(Median(df)));
    sm->set_fraction_of_deadline_roofline_server_misses_median(num(Median(dfs)));
    std::vector<int> order(runs);
    for (int i = 0; i < runs; ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](int a, int b) { return cb[a] < cb[b]; });
    const proto::ServerBenchRun& med = out.runs(order[runs / 2]);
    out.set_roofline_robots(med.roofline_robots());
    out.set_roofline_actions_per_s(num(med.roofline_robots() * 50));
    out.set_roofline_robots_before(med.roofline_robots_before());
    out.set_roofline_robots_after(med.roofline_robots_after());
    out.set_single_row_sampler_robots(num(Median(single)));
    *out.mutable_batched() = med.batched();
    *out.mutable_unbatched() = med.unbatched();
    out.set_capacity_ratio_batched_to_unbatched(med.capacity_ratio_batched_to_unbatched());
    out.set_capacity_fraction_of_roofline(med.capacity_fraction_of_roofline());
    std::fprintf(stderr,
                 "%s over %d runs: batched %.1f robots median (%d..%d, spread %.0f %%), unbatched "
                 "%.1f (%d..%d); roofline %.1f; %.0f %% of roofline; batched above unbatched in "
                 "every run: %s\n",
                 key.c_str(), runs, sm->batched_capacity_median(), sm->batched_capacity_min(),
                 sm->batched_capacity_max(), 100 * sm->batched_capacity_spread(),
                 sm->unbatched_capacity_median(), sm->unbatched_capacity_min(),
                 sm->unbatched_capacity_max(), sm->roofline_robots_median(),
                 100 * sm->fraction_of_roofline_median(), above ? "yes" : "no");
    std::fprintf(stderr,
                 "%s over %d runs, server-caused misses only: batched %.1f robots median (%d..%d, "
                 "spread %.0f %%), unbatched %.1f; %.0f %% of roofline; batched above unbatched in "
                 "every run: %s\n",
                 key.c_str(), runs, sm->batched_capacity_server_misses_median(),
                 sm->batched_capacity_server_misses_min(), sm->batched_capacity_server_misses_max(),
                 100 * sm->batched_capacity_server_misses_spread(),
                 sm->unbatched_capacity_server_misses_median(),
                 100 * sm->fraction_of_roofline_server_misses_median(), above_server ? "yes" : "no");
    std::fprintf(stderr,
                 "%s over %d runs: deadline roofline %.1f robots median; batched %.0f %% of it "
                 "(every miss), %.0f %% (server-caused misses only)\n",
                 key.c_str(), runs, sm->roofline_deadline_robots_median(),
                 100 * sm->fraction_of_deadline_roofline_median(),
                 100 * sm->fraction_of_deadline_roofline_server_misses_median());
    per_sampler.emplace_back(key, std::move(out));
  }
  head.set_load_after(LoadAverage());
  head.set_wall_s(num(std::chrono::duration<double>(Clock::now() - bench_t0).count()));
  // The per-sampler results sit at the top level under their key (ddpm60, ddim10).
  std::vector<std::pair<std::string, const google::protobuf::Message*>> members;
  for (const auto& [key, message] : per_sampler) members.emplace_back(key, &message);
  const std::string js = json::PrintWithMembers(head, members) + "\n";
  std::fputs(js.c_str(), stdout);
  if (!json_path.empty()) {
    std::ofstream f(json_path);
    f << js;
    if (!f) {
      std::fprintf(stderr, "morphd bench server: cannot write %s\n", json_path.c_str());
      return 1;
    }
  }
  return 0;
}

}  // namespace

std::vector<cli::Verb> ServerBenches() {
  return {{"server", "policy-server capacity vs batching off and the compute roofline",
           RunServerBench}};
}

}  // namespace morphd::app
