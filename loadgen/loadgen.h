// The open-loop load generator (issue 8): N virtual robots without physics speak the real wire
// protocol (proto/README.md) to a policy server: one TCP session each, synthetic observations
// over UDP on a fixed 50 Hz schedule with a random phase per robot. Sends follow the schedule
// whatever the replies do (open loop), and every latency is measured from the INTENDED send
// time, so a stalled server or a late sender shows up in the figures (no coordinated omission,
// after wrk2). Latencies go into an HDR-style histogram (latency_histogram.h).
//
// A request is usable when an ACTION_OK or ACTION_DEGRADED reply arrives within
// `usable_ms` of its intended send time; anything else (late, shed, deadline exceeded, invalid,
// lost) is a miss and ranks as +inf in the percentiles.
//
// Where a late reply was late (AttributeLate): the reply carries the server's own receipt ->
// reply time (queue_us + compute_us, from its UDP thread's receipt to the reply handed to
// sendto), and SessionInfo the deadline the server granted for it. A late reply whose server
// time exceeded that deadline is late in the server (`late_server`); any other late reply met
// the server's deadline and was late outside that span (`late_outside`): the generator sent it
// late, or the kernel, the server's receive thread or the generator's receive thread woke late.
// Of those, `late_outside_send_lag` were late by no more than the generator's own send lag for
// that request (sent on time, the reply would have been in time). The receiver reads the
// kernel's receive stamp of each reply (SO_TIMESTAMPNS): `receive_lag` is how long a reply had
// waited in the generator's socket for its thread, `late_outside_receive_lag` the late replies
// that lag explains alone and `late_outside_own_lag` those the generator's two lags (send and
// receive) explain together. These only say where; what counts as a miss is unchanged.
//
// Cost (loadgen/README.md): one sleep per batch of due sends (absolute clock_nanosleep on
// CLOCK_MONOTONIC, 1 ns timer slack), datagrams sealed before they are due and sent together
// by one sendmmsg, one recvmmsg per receiver wake-up, no allocation per request.
//
// Thread-safety: RunLoad is reentrant (each call owns its sockets and threads: one sender, one
// receiver). Blocking; returns after `seconds` plus a short drain.
#pragma once

#include <atomic>
#include <cstdint>
#include <string>
#include <thread>
#include <vector>

#include "loadgen/latency_histogram.h"
#include "proto/results.pb.h"

namespace morphd::loadgen {

struct LoadgenConfig {
  std::string host = "127.0.0.1";  // server address (IPv4)
  uint16_t tcp_port = 7800;        // control plane
  std::string credential = "morphd-dev";
  int robots = 10;                 // virtual robots (sessions)
  double rate_hz = 50;             // per robot
  double seconds = 3;              // measured duration
  double warmup_seconds = 0.5;     // sent but not measured, before the measured part
  double usable_ms = 10;           // a reply later than this after the intended send is a miss
  double requested_deadline_ms = 0;  // Hello.requested_deadline_ms (0 = server default)
  uint64_t seed = 1;               // phases and synthetic observations
  // While the point runs, one SCHED_IDLE thread per CPU the calling thread may use spins, so
  // that no CPU idles (a VM's halted CPU wakes ms late; loadgen/README.md). Any other thread,
  // the server's included, takes such a CPU at once. Off by default (KeepAwake: it measured
  // worse on the 2-cpu VM).
  bool keep_awake = false;
};

struct LoadgenResult {
  int robots = 0;
  uint64_t sent = 0;        // measured requests
  uint64_t ok = 0, degraded = 0, shed = 0, deadline_exceeded = 0, invalid = 0, other = 0;
  uint64_t lost = 0;        // no reply at all
  uint64_t late = 0;        // OK/DEGRADED but after usable_ms
  uint64_t late_server = 0;   // of `late`: the server's receipt -> reply time over its deadline
  uint64_t late_outside = 0;  // of `late`: the server met its deadline (late = server + outside)
  uint64_t late_outside_send_lag = 0;  // of `late_outside`: explained by the request's send lag
  double late_send_lag_max_us = 0;     // the largest send lag of a late request
  double late_transit_max_us = 0;      // of late_outside: the largest round trip minus send lag
                                       // minus server time (kernel, wake-ups of both ends)
  uint64_t late_outside_receive_lag = 0;  // of `late_outside`: explained by the receive lag
  uint64_t late_outside_own_lag = 0;  // of `late_outside`: explained by send + receive lag
  double server_deadline_ms = 0;       // the deadline SessionInfo granted (robot 0's)
  LatencyHistogram rtt;     // us from the intended send time; misses rank last
  LatencyHistogram server;  // us, receipt -> reply on the server (queue_us + compute_us)
  LatencyHistogram receive_lag;  // us, kernel receipt -> read by the receiver (answered requests)
  double send_lag_p99_us = 0;  // how late the generator itself sent (its own health)
  double receive_lag_p99_us = 0;  // how late its receiver read the replies
  int keep_awake_cpus = 0;     // keep_awake: spinners that ran at SCHED_IDLE
  // CPU over the run (its sends, warm-up included, and the 200 ms drain), in cores: the
  // generator's two threads (sender + receiver), and the whole process (in `bench server` the
  // servers run in it, so the difference is theirs; keep_awake's spinners count there too).
  double loadgen_cpu_cores = 0;
  double process_cpu_cores = 0;
  double mean_batch_rows = 0;  // Action.batch_rows over answered requests
  double mean_steps = 0;       // Action.steps_used over OK/DEGRADED
  std::string error;           // set when sessions could not be opened

  uint64_t misses() const { return late + lost + shed + deadline_exceeded + invalid + other; }
  double miss_fraction() const { return sent ? double(misses()) / double(sent) : 1.0; }
  // Every miss but the replies late only outside the server (lost replies count: nobody knows
  // where they were lost).
  uint64_t server_misses() const { return misses() - late_outside; }
  double server_miss_fraction() const { return sent ? double(server_misses()) / double(sent) : 1.0; }
  double degraded_fraction() const { return sent ? double(degraded) / double(sent) : 0.0; }
  double p_ms(double q) const { return rtt.QuantileUs(q) / 1000.0; }
};

LoadgenResult RunLoad(const LoadgenConfig& config);

// `LoadgenConfig::keep_awake`, for as long as it lives: one thread per CPU the creating thread
// may run on, pinned there at SCHED_IDLE, spinning on `pause`. A CPU that never idles is never
// halted, and a VM's hypervisor wakes a halted virtual CPU late (ms on this machine). Any
// thread of another policy that wakes on such a CPU takes it at once (SCHED_IDLE yields to every
// other class). A spinner that cannot get SCHED_IDLE does not spin; `running()` counts those
// that do. Measured on the 2-cpu VM (server/README.md, issue 17 session 9) it made the bench's
// figures worse (presumably the host preempts virtual CPUs that never idle), so it is off.
class KeepAwake {
 public:
  explicit KeepAwake(bool on);
  ~KeepAwake();
  KeepAwake(const KeepAwake&) = delete;
  KeepAwake& operator=(const KeepAwake&) = delete;
  int running() const { return running_.load(); }

 private:
  std::atomic<bool> stop_{false};
  std::atomic<int> running_{0}, decided_{0};
  std::vector<std::thread> threads_;
};

// Where one reply `latency_ns` after its intended send was late (above), given the server's
// receipt -> reply time `server_us` and the deadline it granted, `deadline_ms`.
enum class Lateness { kInTime, kServer, kOutside };
Lateness AttributeLate(int64_t latency_ns, int64_t usable_ns, uint64_t server_us, double deadline_ms);
// A reply late outside the server that would have been in time had the generator sent it on
// schedule: its latency minus the request's send lag is within `usable_ns`.
bool LateBySendLag(int64_t latency_ns, int64_t send_lag_ns, int64_t usable_ns);
// ... in time had the generator sent it on schedule and read it as the kernel queued it.
bool LateByOwnLag(int64_t latency_ns, int64_t send_lag_ns, int64_t receive_lag_ns,
                  int64_t usable_ns);

// What "served" means for a capacity figure.
struct CapacityCriteria {
  double p99_ms = 10;               // p99 round trip from the intended send time
  double max_miss_fraction = 0.001; // < 0.1 % misses
  double max_degraded_fraction = 1.0;  // 1 = degraded answers count as served
  // Count only the misses the server caused (server_miss_fraction: a reply late only outside
  // the server is not a miss). The p99 bound is unchanged. Off: every miss counts (strict).
  bool server_misses_only = false;
};
bool Meets(const LoadgenResult& r, const CapacityCriteria& c);

// Runs RunLoad for each robot count in `counts` (ascending) and returns every point; stops
// early after `patience` consecutive points that fail `c`. A point that fails is measured once
// more and the better of the two kept (`retry_failed`), because a shared machine's scheduling
// noise can sink a single run. `on_point` sees each kept point as it ends.
std::vector<LoadgenResult> Sweep(LoadgenConfig config, const std::vector<int>& counts,
                                 const CapacityCriteria& c, int patience,
                                 void (*on_point)(const LoadgenResult&, void*) = nullptr,
                                 void* user = nullptr, bool retry_failed = true);
// The knee: the largest measured robot count that meets `c` (0 if none). With `strict`, only
// counts below the first failing one qualify.
int Knee(const std::vector<LoadgenResult>& points, const CapacityCriteria& c, bool strict = false);

// A point as its result message (proto/results.proto LoadgenPoint), figures to the digits they
// are worth (ms to 1 us, fractions to 1e-5).
proto::LoadgenPoint PointMessage(const LoadgenResult& r);

}  // namespace morphd::loadgen
