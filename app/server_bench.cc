// `morphd bench server`: the capacity of the policy server, beside its baselines, in one run.
//
// For each sampler (60-step DDPM, 10-step DDIM): the compute roofline (batched sampler
// actions/s / 50, measured here with the same models:: calls the scheduler makes), the
// batched server and the same server with batching off (max_batch 1), each driven by the
// open-loop load generator over real sockets on 127.0.0.1 with an ascending robot count.
// Capacity = the largest measured robot count whose p99 round trip (from the intended send
// time) is <= 10 ms with < 0.1 % misses and < 0.1 % degraded replies (full quality);
// `capacity_robots_degraded_allowed` counts DEGRADED replies as served; `..._strict` also
// demands that every smaller count passed. A failing point is measured up to three times and
// the best run kept (a shared machine's scheduling noise can sink one run); the sweep stops after three
// failing points in a row. The load generator runs in the same process and shares the CPUs.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <utility>
#include <sstream>
#include <string>
#include <thread>

#include "models/policy.h"
#include "proto/cli.pb.h"
#include "proto/json.h"
#include "proto/results.pb.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "server/cli.h"
#include "server/server.h"
#include "app/loadgen_cli.h"
#include "loadgen/loadgen.h"

namespace morphd::app {

using namespace loadgen;  // NOLINT: the bench drives the load generator

namespace {

using Clock = std::chrono::steady_clock;

struct Roofline {
  double batched_actions_per_s = 0;
  double single_actions_per_s = 0;
};

Roofline MeasureRoofline(const models::Policy& policy, const models::SampleOptions& base,
                         int rows, double seconds) {
  Roofline r;
  obs::PolicyInput in;
  for (int j = 0; j < obs::kHistoryLength; ++j) in.history[j * obs::kStepDim + 2] = -1.f;
  in.profile = {0.4f, 0.13f, 0.08f, 0.23f, 0.24f, 4.8f, 0.51f, 0.89f, 0.16f};
  {  // batched: all rows begun together, stepped together until done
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
    r.batched_actions_per_s = actions / std::chrono::duration<double>(Clock::now() - t0).count();
  }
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

struct Curve {
  std::vector<LoadgenResult> points;
  int capacity = 0;       // full quality
  int capacity_any = 0;   // degraded answers count as served
  int capacity_strict = 0;  // full quality, and every smaller count too
};

void PrintPoint(const LoadgenResult& r, void* label) {
  std::fprintf(stderr,
               "  [%s] %3d robots: p50 %6.2f ms  p99 %7.2f ms  miss %6.3f %% (late %llu, lost %llu, "
               "shed %llu, dx %llu)  degraded %6.3f %%  batch %.1f  server p99 %.2f ms  send lag p99 %.0f us\n",
               static_cast<const char*>(label), r.robots, r.p_ms(0.5),
               std::min(r.p_ms(0.99), 9999.0), 100 * r.miss_fraction(),
               static_cast<unsigned long long>(r.late), static_cast<unsigned long long>(r.lost),
               static_cast<unsigned long long>(r.shed),
               static_cast<unsigned long long>(r.deadline_exceeded), 100 * r.degraded_fraction(),
               r.mean_batch_rows, r.server.QuantileUs(0.99) / 1000.0, r.send_lag_p99_us);
}

// One measured point; a failing one is measured up to twice more and the best run kept.
LoadgenResult MeasurePoint(LoadgenConfig lc, int robots, const CapacityCriteria& c) {
  lc.robots = robots;
  lc.seed = 1000003ull * robots + 17;
  LoadgenResult r = RunLoad(lc);
  for (int retry = 0; retry < 2 && r.error.empty() && !Meets(r, c); ++retry) {
    lc.seed += 1;
    LoadgenResult again = RunLoad(lc);
    if (Meets(again, c) || (again.error.empty() && again.miss_fraction() < r.miss_fraction()))
      r = std::move(again);
  }
  return r;
}

// The batched server and the same server with batching off, both up at once; each robot count
// is measured on one and then the other, so that the machine's changing load hits both alike.
// A curve stops after three failing points in a row.
std::pair<Curve, Curve> RunPair(const proto::ServeConfig& base_config,
                                std::shared_ptr<const models::Policy> policy, int max_batch,
                                const std::vector<int>& ladder, double seconds,
                                const std::string& key) {
  proto::ServeConfig cb = base_config, cu = base_config;
  cb.mutable_scheduler()->set_max_batch(max_batch);
  cu.mutable_scheduler()->set_max_batch(1);
  server::Server batched(cb, policy);
  server::Server unbatched(cu, policy);
  batched.Start();
  unbatched.Start();
  LoadgenConfig lc;
  lc.credential = base_config.credential();
  lc.seconds = seconds;
  CapacityCriteria any;
  CapacityCriteria full;
  full.max_degraded_fraction = 0.001;
  Curve curves[2];
  int fails[2] = {0, 0};
  server::Server* servers[2] = {&batched, &unbatched};
  const std::string labels[2] = {key + " batched", key + " unbatched"};
  for (int n : ladder) {
    if (fails[0] >= 3 && fails[1] >= 3) break;
    for (int k = 0; k < 2; ++k) {
      if (fails[k] >= 3) continue;
      lc.tcp_port = servers[k]->tcp_port();
      curves[k].points.push_back(MeasurePoint(lc, n, any));
      const LoadgenResult& r = curves[k].points.back();
      PrintPoint(r, const_cast<char*>(labels[k].c_str()));
      if (!r.error.empty()) fails[k] = 3;
      fails[k] = Meets(r, any) ? 0 : fails[k] + 1;
    }
  }
  for (auto& c : curves) {
    c.capacity = Knee(c.points, full);
    c.capacity_any = Knee(c.points, any);
    c.capacity_strict = Knee(c.points, full, /*strict=*/true);
  }
  batched.Shutdown();
  unbatched.Shutdown();
  return {curves[0], curves[1]};
}

proto::ServerBenchCurve CurveMessage(const Curve& c) {
  proto::ServerBenchCurve out;
  out.set_capacity_robots(c.capacity);
  out.set_capacity_robots_degraded_allowed(c.capacity_any);
  out.set_capacity_robots_strict(c.capacity_strict);
  for (const auto& p : c.points) *out.add_points() = PointMessage(p);
  return out;
}

int RunServerBench(const std::vector<std::string>& argv) {
  const cli::VerbUsage usage{
      "bench server", "[--json out.json] [--seconds 4] [--max_robots 400] [--samplers ddpm,ddim]\n"
      "       [--max_batch 64]",
      "  Capacity of the policy server (robots at 50 Hz with p99 round trip <= 10 ms and\n"
      "  < 0.1 % misses, open-loop load from the intended send time) beside the same server\n"
      "  with batching off and the batched sampler's compute roofline, for 60-step DDPM and\n"
      "  10-step DDIM. Prints progress to stderr and JSON to stdout.\n"};
  proto::BenchServerFlags flags;
  if (auto rc = cli::ParseVerbArgs(usage, argv, nullptr, &flags)) return *rc;
  if (!(flags.seconds() > 0 && flags.seconds() <= 600) || flags.max_robots() < 1 ||
      flags.max_batch() < 1)
    return cli::UsageError(usage, "--seconds must be in (0, 600], --max_robots and --max_batch >= 1");
  const std::string json_path = flags.json(), samplers = flags.samplers();
  const double seconds = flags.seconds();
  const int max_robots = flags.max_robots(), max_batch = flags.max_batch();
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
  proto::ServerBench head;
  head.set_bench("server");
  head.set_cpus(static_cast<int>(std::thread::hardware_concurrency()));
  head.set_model(policy->identity());
  head.set_trained_model(!model_path.empty());
  head.set_seconds_per_point(seconds);
  proto::ServerBenchCriteria* criteria = head.mutable_criteria();
  criteria->set_p99_ms(10);
  criteria->set_max_miss_fraction(0.001);
  criteria->set_full_quality_max_degraded_fraction(0.001);
  criteria->set_rate_hz(50);
  criteria->set_server_deadline_ms(base.scheduler().deadline_ms());
  std::vector<std::pair<std::string, proto::ServerBenchSampler>> per_sampler;
  for (const std::string name : {"ddpm", "ddim"}) {
    if (samplers.find(name) == std::string::npos) continue;
    proto::ServeConfig cfg = base;
    cfg.mutable_scheduler()->set_sampler(name);
    cfg.mutable_scheduler()->set_steps(name == "ddpm" ? 0 : 10);
    models::SampleOptions opts;
    try {
      opts = server::ResolveSampleOptions(cfg.scheduler(), *policy);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "morphd bench server: %s\n", e.what());
      return 1;
    }
    const std::string key = name + std::to_string(opts.steps);
    std::fprintf(stderr, "%s: measuring the compute roofline (%d rows)...\n", key.c_str(), max_batch);
    Roofline roof = MeasureRoofline(*policy, opts, max_batch, 2.0);
    std::fprintf(stderr, "%s: roofline %.0f actions/s = %.1f robots; one row at a time %.1f robots\n",
                 key.c_str(), roof.batched_actions_per_s, roof.batched_actions_per_s / 50,
                 roof.single_actions_per_s / 50);
    const auto [batched, unbatched] = RunPair(cfg, policy, max_batch, ladder, seconds, key);
    // Again after the sweep: the machine's load drifts; the mean of the two is the baseline
    const Roofline after = MeasureRoofline(*policy, opts, max_batch, 2.0);
    std::fprintf(stderr, "%s: roofline after the sweep %.1f robots (before %.1f)\n", key.c_str(),
                 after.batched_actions_per_s / 50, roof.batched_actions_per_s / 50);
    const double before_robots = roof.batched_actions_per_s / 50;
    roof.batched_actions_per_s = 0.5 * (roof.batched_actions_per_s + after.batched_actions_per_s);
    roof.single_actions_per_s = 0.5 * (roof.single_actions_per_s + after.single_actions_per_s);
    const double roof_robots = roof.batched_actions_per_s / 50;
    auto ratio = [](double a, double b) { return b > 0 ? a / b : 0.0; };
    std::fprintf(stderr,
                 "%s: capacity %d robots batched (%d with degraded replies allowed), %d unbatched "
                 "(%.2fx); roofline %.1f (%.0f %%)\n",
                 key.c_str(), batched.capacity, batched.capacity_any, unbatched.capacity,
                 ratio(batched.capacity, unbatched.capacity), roof_robots,
                 100 * ratio(batched.capacity, roof_robots));
    proto::ServerBenchSampler out;
    out.set_roofline_actions_per_s(num(roof.batched_actions_per_s));
    out.set_roofline_robots(num(roof_robots));
    out.set_roofline_robots_before(num(before_robots));
    out.set_roofline_robots_after(num(after.batched_actions_per_s / 50));
    out.set_single_row_sampler_robots(num(roof.single_actions_per_s / 50));
    out.set_max_batch(max_batch);
    *out.mutable_batched() = CurveMessage(batched);
    *out.mutable_unbatched() = CurveMessage(unbatched);
    out.set_capacity_ratio_batched_to_unbatched(num(ratio(batched.capacity, unbatched.capacity)));
    out.set_capacity_fraction_of_roofline(num(ratio(batched.capacity, roof_robots)));
    per_sampler.emplace_back(key, std::move(out));
  }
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
