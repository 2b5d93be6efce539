#include "app/server_bench_ladder.h"

#include <pthread.h>

#include <algorithm>
#include <cstdio>

#include "server/server.h"

namespace morphd::app {

using namespace loadgen;  // NOLINT: the ladder drives the load generator

Pinning MakePinning(const std::string& mode) {
  Pinning p;
  cpu_set_t allowed;
  CPU_ZERO(&allowed);
  std::vector<int> cpus;
  if (sched_getaffinity(0, sizeof allowed, &allowed) == 0)
    for (int c = 0; c < CPU_SETSIZE; ++c)
      if (CPU_ISSET(c, &allowed)) cpus.push_back(c);
  const int n = static_cast<int>(cpus.size());
  if (mode == "off") {
    p.note = "off (--pin off)";
    return p;
  }
  if (n < 2 || (mode == "auto" && n < 4)) {
    p.note = "not pinned: " + std::to_string(n) +
             " cpus (auto pins from 4; one core for the load generator would take half of two "
             "from the server)";
    return p;
  }
  p.on = true;
  CPU_ZERO(&p.server);
  CPU_ZERO(&p.loadgen);
  for (int i = 0; i + 1 < n; ++i) CPU_SET(cpus[i], &p.server);
  CPU_SET(cpus[n - 1], &p.loadgen);
  p.note = "load generator on cpu " + std::to_string(cpus[n - 1]) + ", servers and roofline on " +
           std::to_string(n - 1) + " other cpu(s)";
  return p;
}

namespace {

// The points of `points` where `mask` is set (all of them with an empty mask).
std::vector<LoadgenResult> Masked(const std::vector<LoadgenResult>& points,
                                  const std::vector<bool>& mask) {
  std::vector<LoadgenResult> out;
  for (size_t i = 0; i < points.size(); ++i)
    if (mask.empty() || mask[i]) out.push_back(points[i]);
  return out;
}

unsigned long long U(uint64_t v) { return static_cast<unsigned long long>(v); }

void PrintPoint(const LoadgenResult& r, void* label) {
  std::fprintf(stderr,
               "  [%s] %3d robots: p50 %6.2f ms  p99 %7.2f ms  miss %6.3f %% (late %llu = server %llu + "
               "outside %llu [send lag %llu, receive lag %llu, both %llu], lost %llu, shed %llu, dx %llu)  "
               "server-caused miss %6.3f %%  degraded %6.3f %%  batch %.1f  server p99 %.2f ms  "
               "send lag p99 %.0f us  receive lag p99 %.0f us  cpu: generator %.2f, all %.2f cores\n",
               static_cast<const char*>(label), r.robots, r.p_ms(0.5),
               std::min(r.p_ms(0.99), 9999.0), 100 * r.miss_fraction(), U(r.late), U(r.late_server),
               U(r.late_outside), U(r.late_outside_send_lag), U(r.late_outside_receive_lag),
               U(r.late_outside_own_lag), U(r.lost), U(r.shed), U(r.deadline_exceeded),
               100 * r.server_miss_fraction(), 100 * r.degraded_fraction(), r.mean_batch_rows,
               r.server.QuantileUs(0.99) / 1000.0, r.send_lag_p99_us, r.receive_lag_p99_us,
               r.loadgen_cpu_cores, r.process_cpu_cores);
}


// One measured point; a failing one is measured again as `rule` allows (every try kept).
void MeasurePoint(LoadgenConfig lc, int robots, const PointLength& length,
                  const CapacityCriteria& c, const RetryRule& rule, const Pinning& pin,
                  const std::string& label, bool strict_ladder, const server::Scheduler& scheduler,
                  Curve* curve) {
  lc.robots = robots;
  lc.seconds = length.Seconds(robots, lc.rate_hz);
  lc.seed = 1000003ull * robots + 17;
  int retries_left = rule.retries, stall_retries_left = rule.stall_retries;
  for (int attempt = 0;; ++attempt) {
    pin.Apply(pin.loadgen);
    const server::Scheduler::Decisions before = scheduler.decisions();
    LoadgenResult r = RunLoad(lc);
    const server::Scheduler::Decisions after = scheduler.decisions();
    pin.Apply(pin.server);
    PrintPoint(r, const_cast<char*>(label.c_str()));
    const bool ok = r.error.empty() && Meets(r, c);
    const bool error = !r.error.empty();
    const bool stall = !ok && !error && rule.host_stall_us > 0 && r.send_lag_p99_us > rule.host_stall_us;
    if (stall)
      std::fprintf(stderr, "  [%s] %3d robots: host stall (load generator send lag p99 %.0f us > %.0f)%s\n",
                   label.c_str(), robots, r.send_lag_p99_us, rule.host_stall_us,
                   stall_retries_left > 0 ? ": measuring again" : "");
    curve->points.push_back(std::move(r));
    curve->attempts.push_back(attempt);
    curve->stalls.push_back(stall);
    curve->strict.push_back(strict_ladder);
    curve->decisions.push_back(after.Since(before));
    if (ok || error) return;
    if (stall && stall_retries_left > 0) {
      --stall_retries_left;
    } else if (retries_left > 0) {
      --retries_left;
    } else {
      return;
    }
    lc.seed += 1;
  }
}

struct Arm {
  Curve curve;  // in measuring order (RunPair sorts it by robot count at the end)
  int fails = 0;              // failing coarse points in a row, every miss counted
  int server_fails = 0;       // failing coarse points in a row, server-caused misses only
  bool strict_stopped = false;  // the strict ladder has ended
  bool stopped = false;         // the whole ladder has ended
  // A try of `n` robots meets `c` (among the strict ladder's points with `strict_only`).
  bool Passes(int n, const CapacityCriteria& c, bool strict_only) const {
    for (size_t i = 0; i < curve.points.size(); ++i)
      if (curve.points[i].robots == n && (!strict_only || curve.strict[i]) && Meets(curve.points[i], c))
        return true;
    return false;
  }
};

}  // namespace

// The batched server and the same server with batching off, both up at once; each robot count
// is measured on one and then the other. A curve's strict ladder stops after `patience` failing
// points in a row (degraded allowed, every miss counted), exactly as before the server-misses
// figure existed; the ladder then goes on, for that figure only, until `patience` points in a
// row fail it (full quality, only server-caused misses counted). Then up to `bisect` points
// narrow each full-quality knee: the strict one among the strict ladder's points, then the
// server-misses one.
std::pair<Curve, Curve> RunPair(const proto::ServeConfig& base_config,
                                std::shared_ptr<const models::Policy> policy, int max_batch,
                                int threads, const std::vector<int>& ladder,
                                const PointLength& length, const RetryRule& rule, int bisect, int patience,
                                const Pinning& pin, const std::string& key, bool keep_awake) {
  proto::ServeConfig cb = base_config, cu = base_config;
  cb.mutable_scheduler()->set_max_batch(max_batch);
  cb.mutable_scheduler()->set_threads(threads);
  cu.mutable_scheduler()->set_max_batch(1);
  pin.Apply(pin.server);
  server::Server batched(cb, policy);
  server::Server unbatched(cu, policy);
  batched.Start();
  unbatched.Start();
  LoadgenConfig lc;
  lc.credential = base_config.credential();
  lc.keep_awake = keep_awake;
  CapacityCriteria any;
  CapacityCriteria full;
  full.max_degraded_fraction = 0.001;
  CapacityCriteria any_server = any, full_server = full;
  any_server.server_misses_only = full_server.server_misses_only = true;
  Arm arms[2];
  server::Server* servers[2] = {&batched, &unbatched};
  const std::string labels[2] = {key + " batched", key + " unbatched"};
  for (int n : ladder) {
    if (arms[0].stopped && arms[1].stopped) break;
    for (int k = 0; k < 2; ++k) {
      Arm& a = arms[k];
      if (a.stopped) continue;
      lc.tcp_port = servers[k]->tcp_port();
      const bool strict = !a.strict_stopped;
      MeasurePoint(lc, n, length, strict ? any : full_server, rule, pin,
                   strict ? labels[k] : labels[k] + " (server misses only)", strict,
                   servers[k]->scheduler(), &a.curve);
      const LoadgenResult& r = a.curve.points.back();
      if (strict) {
        a.fails = Meets(r, any) ? 0 : a.fails + 1;
        if (a.fails >= patience) a.strict_stopped = true;
      }
      // Beyond the strict ladder only the full-quality server-misses figure is reported, so
      // that is what ends it (degraded replies would let an overloaded arm pass for ever).
      a.server_fails = a.Passes(n, a.strict_stopped && !strict ? full_server : any_server, false)
                           ? 0 : a.server_fails + 1;
      if (!r.error.empty()) a.strict_stopped = true, a.stopped = true;
      if (a.strict_stopped && a.server_fails >= patience) a.stopped = true;
    }
  }
  // Narrow each full-quality knee: between the largest count that passed and the next
  // measured count above it; the strict knee among the strict ladder's points.
  for (int step = 0; step < bisect; ++step) {
    for (int pass = 0; pass < 2; ++pass) {
      const bool strict = pass == 0;
      const CapacityCriteria& c = strict ? full : full_server;
      for (int k = 0; k < 2; ++k) {
        Arm& a = arms[k];
        const std::vector<LoadgenResult> pts = Masked(a.curve.points, strict ? a.curve.strict : std::vector<bool>());
        const int lo = Knee(pts, c);
        int hi = 0;
        for (const auto& p : pts)
          if (p.robots > lo && (hi == 0 || p.robots < hi)) hi = p.robots;
        if (hi == 0 || hi - lo <= 1) continue;
        const int mid = lo == 0 ? std::max(1, hi / 2) : (lo + hi) / 2;
        if (mid == lo || mid == hi || a.Passes(mid, c, strict)) continue;
        lc.tcp_port = servers[k]->tcp_port();
        MeasurePoint(lc, mid, length, c, rule, pin,
                     labels[k] + (strict ? " bisect" : " bisect (server misses only)"), strict,
                     servers[k]->scheduler(), &a.curve);
      }
    }
  }
  Curve out[2];
  for (int k = 0; k < 2; ++k) {
    // Sorted by robot count (tries of one count in order), so that `strict` reads the ladder.
    std::vector<size_t> order(arms[k].curve.points.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) {
      return arms[k].curve.points[x].robots < arms[k].curve.points[y].robots;
    });
    for (size_t i : order) {
      out[k].points.push_back(arms[k].curve.points[i]);
      out[k].attempts.push_back(arms[k].curve.attempts[i]);
      out[k].stalls.push_back(arms[k].curve.stalls[i]);
      out[k].strict.push_back(arms[k].curve.strict[i]);
      out[k].decisions.push_back(arms[k].curve.decisions[i]);
    }
    Curve& c = out[k];
    const std::vector<LoadgenResult> strict_points = Masked(c.points, c.strict);
    c.capacity = Knee(strict_points, full);
    c.capacity_any = Knee(strict_points, any);
    c.capacity_strict = Knee(strict_points, full, /*strict=*/true);
    c.capacity_server = Knee(c.points, full_server);
    for (int at : c.attempts) c.retries += at > 0;
    for (bool st : c.stalls) c.host_stalls += st;
  }
  batched.Shutdown();
  unbatched.Shutdown();
  return {out[0], out[1]};
}

proto::ServerBenchCurve CurveMessage(const Curve& c) {
  proto::ServerBenchCurve out;
  out.set_capacity_robots(c.capacity);
  out.set_capacity_robots_degraded_allowed(c.capacity_any);
  out.set_capacity_robots_strict(c.capacity_strict);
  out.set_capacity_robots_server_misses(c.capacity_server);
  out.set_retries(c.retries);
  out.set_host_stalls(c.host_stalls);
  CapacityCriteria full;
  full.max_degraded_fraction = 0.001;
  for (size_t i = 0; i < c.points.size(); ++i) {
    proto::LoadgenPoint* p = out.add_points();
    *p = PointMessage(c.points[i]);
    if (i < c.attempts.size()) p->set_attempt(c.attempts[i]);
    if (i < c.stalls.size() && c.stalls[i]) p->set_host_stall(true);
    const bool strict = i >= c.strict.size() || c.strict[i];
    if (!strict) p->set_beyond_strict_ladder(true);
    if (i < c.decisions.size()) {
      const server::Scheduler::Decisions& d = c.decisions[i];
      auto* m = p->mutable_decisions();
      m->set_held(d.held);
      m->set_joined_shortened(d.joined_shortened);
      m->set_rows_shortened(d.rows_shortened);
      m->set_stalls(d.stalls);
      m->set_multi_thread_iterations(d.multi_thread_iterations);
      m->set_deferred(d.deferred);
      m->set_deferred_whole(d.deferred_whole);
    }
    if (strict && c.points[i].robots == c.capacity && Meets(c.points[i], full)) {
      out.set_capacity_p99_ms(p->p99_ms());
      out.set_capacity_server_p99_ms(p->server_p99_ms());
    }
  }
  return out;
}

}  // namespace morphd::app
