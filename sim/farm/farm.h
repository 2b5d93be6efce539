// The client farm (issue 8): simulated Go1, Stoch 4 and Stoch 5 robots (sim::World, Simbody),
// each driven by the real robot daemon (clients::RobotDaemon: observation history, session,
// safety watchdog) with its own ClientSession, i.e. its own TCP session and UDP socket, against
// one policy server: in this process (`serve`, which the farm can restart during the run) or at
// an external address.
//
// Per robot the daemon's backend is in-process (FarmWorld in farm_world.h): it reads the world's
// latest state and hands the daemon's joint command (targets, kp, kd) to the world's PD, as the
// sim bridge (sim/bridge/sim_robot.h) does over the robots' low-level UDP wire; the link codec
// itself is not exercised here (tests/sim/bridge does that).
//
// Two clocks (FarmConfig.clock):
//   realtime: every world steps on the wall clock in its own thread (world_step_s), whatever
//             the answers do; the daemon ticks at 50 Hz in another thread with a random phase,
//             waits for its answer until answer_deadline_s into the tick, and the command
//             reaches the world at its next step. A late answer costs what it costs a robot.
//   lockstep: one thread per robot; each tick the daemon waits for its answer (up to
//             lockstep_wait_s), then the world steps one control period. Safety runs on the
//             simulated clock, so the result does not depend on the machine's speed (answers
//             slower than the deadline are still applied, and counted late). Runs are
//             bit-identical only if the policy's answers are: the server seeds its sampling
//             noise per (session id, sequence) and session ids are random, so two lockstep
//             runs of a stochastic policy differ (the injected faults do not: seeded).
//
// Every observation sent ends in exactly one of: answered (a usable answer within the
// deadline), late (an answer came, but after the deadline, or refused: SHED, DEADLINE_EXCEEDED,
// ...), lost (no answer at all by the end of the run). Latencies are measured from the tick's
// intended time (no coordinated omission) into HDR-style histograms; lost ones rank last.
//
// Thread-safety: RunFarm is blocking and reentrant (each call owns its threads and sockets).
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <functional>
#include <string>
#include <vector>

#include "proto/farm.pb.h"
#include "proto/results.pb.h"
#include "sim/eval/metrics.h"
#include "loadgen/latency_histogram.h"

namespace morphd::farm {

using loadgen::LatencyHistogram;

// One daemon tick, for drills (FarmHooks.record_timeline): when it was meant to start
// (monotonic seconds), whether a usable answer came in time and when, and which server the
// session was on ("ip:port", "" without one) when the tick began and when it ended (a failover
// inside the tick changes it).
struct FarmTick {
  double intended_s = 0;
  bool answered = false;
  double answer_s = 0;
  std::string server_at_start;
  std::string server;  // at the end: the one that answered, if one did
};

struct FarmRobotReport {
  std::string name;                  // "go1#0"
  std::string robot;                 // description name: go1, stoch4, stoch5
  // Exchanges: ticks = sent + no_session + not_asked; sent = answered + late + lost.
  uint64_t ticks = 0;                // daemon ticks
  uint64_t sent = 0;                 // observations sent (including those the faults lose)
  uint64_t answered = 0;             // usable answer within the deadline
  uint64_t late = 0;                 // answer after the deadline, or a refusal status
  uint64_t refused = 0;              // of late: SHED / DEADLINE_EXCEEDED / INVALID answers
  uint64_t lost = 0;                 // never answered
  uint64_t no_session = 0;           // ticks without a session (nothing sent)
  uint64_t not_asked = 0;            // ticks the daemon did not ask (tilt stop latched)
  uint64_t fault_dropped_out = 0;    // observations the injected faults lost
  uint64_t fault_dropped_back = 0;   // answers the injected faults lost
  uint64_t session_answered = 0;     // the session's own count of usable answers (check)
  uint64_t session_sent = 0;         // the session's own count of sent observations (check)
  uint64_t sessions = 0;             // sessions opened (1 + reconnects)
  LatencyHistogram rtt;              // us from the tick's intended time; lost rank last
  // Safety watchdog (clients/safety.h): entries into each state.
  uint64_t holds = 0;                // kHold: no answer, last targets held
  uint64_t crouches = 0;             // kRampToSafe: silent for hold_s, ramping to the crouch
  uint64_t resumes = 0;              // kRampToSafe/kSafe -> kBlendBack: answers back after a
                                     // crouch (not the blend-in after standing up)
  uint64_t tilt_stops = 0;           // kStopped (latched damping)
  uint64_t rejected_actions = 0;     // answers refused by safety (NaN/Inf, out of range)
  uint64_t clamped_joints = 0, rate_limited_joints = 0;
  uint64_t active_ticks = 0;         // ticks spent in kActive (the policy in charge)
  uint64_t held_ticks = 0;           // ticks spent in kHold (last targets held, no answer)
  std::vector<FarmTick> timeline;    // every tick, only with FarmHooks.record_timeline
  // Walking (sim/eval/metrics.h over the 50 Hz log; steady part only).
  eval::EpisodeMetrics metrics;
  int falls = 0;                     // times the world reported a fall (rising edges)
  std::string fall_reason;           // of the first fall
  double distance_m = 0;             // trunk displacement in the world xy plane
  // Real-time health (realtime clock; lockstep: 0).
  double sim_time_s = 0;             // simulated at the end
  double world_lag_p99_ms = 0;       // how late world steps ran against the wall clock
  double world_lag_max_ms = 0;
  double tick_lag_p99_ms = 0;        // how late daemon ticks started
  std::vector<eval::TickRecord> log;  // the 50 Hz log (plots)
};

struct FarmReport {
  std::string clock;
  double duration_s = 0;             // configured
  double wall_s = 0;                 // the run took
  double deadline_ms = 0;            // what counted as in time
  std::string server;                // "in-process" or host:port
  std::string model;                 // identity of the in-process server's policy ("" external)
  bool trained_model = false;        // the in-process server loaded a model file
  std::string sampler;               // of the in-process server, e.g. "ddpm60"
  int server_restarts = 0;
  double restart_at_s = -1, restart_down_s = 0;  // as done (wall s into the run)
  proto::FarmFaults faults;
  std::vector<FarmRobotReport> robots;
  LatencyHistogram rtt;              // all robots
  // Whole-farm sums.
  uint64_t ticks = 0, sent = 0, answered = 0, late = 0, lost = 0, no_session = 0;
  uint64_t holds = 0, crouches = 0, resumes = 0, tilt_stops = 0, falls = 0;
  // Realtime: every world kept the wall clock (world step lag p99 < one control period and
  // simulated >= 98 % of the wall time) and misses (late + lost) < 1 % of sent.
  bool kept_real_time = false;
  double miss_fraction() const { return sent ? double(late + lost) / double(sent) : 1.0; }
};

// Live counts of a running farm, for a status line printed by another thread (`morphd demo`):
// the robots' threads add to them after every tick. At the end ticks, sent, answered and falls
// equal the report's sums; late and lost lag the report's by the exchanges still unresolved
// (an answer may still come) that the end of the run counts (so sent - answered is what missed
// so far).
struct FarmLive {
  std::atomic<uint64_t> ticks{0}, sent{0}, answered{0}, late{0}, lost{0}, holds{0}, falls{0};
  std::atomic<double> sim_time_s{0};  // simulated time of the last robot to tick
  // Round trips recorded so far (all robots); read with the mutex held.
  std::mutex mu;
  LatencyHistogram rtt;
  void Record(uint64_t us) {
    std::lock_guard<std::mutex> lock(mu);
    rtt.Record(us);
  }
  void RecordMissing() {
    std::lock_guard<std::mutex> lock(mu);
    rtt.RecordMissing();
  }
};

// What a caller sees of a running farm (FarmHooks.during_run), e.g. a drill that kills servers.
struct FarmRunning {
  double t0 = 0;  // monotonic seconds at which the robots' clocks started
  // The server address each robot's session is on now ("ip:port", "" without one), in order.
  std::function<std::vector<std::string>()> servers;
  const std::atomic<bool>* done = nullptr;  // true once every robot's clock has run out
};
struct FarmHooks {
  // Called on a thread of its own once the robots' clocks run; the farm waits for it to return
  // before it ends the sessions.
  std::function<void(const FarmRunning&)> during_run;
  bool record_timeline = false;  // fill FarmRobotReport.timeline
};

// Runs the farm. Throws ConfigError naming the field for a bad config; std::runtime_error when
// the in-process server cannot start. `live` (may be null) receives the counts as they happen;
// `hooks` are for drills (app/drill.h).
FarmReport RunFarm(const proto::FarmConfig& config, FarmLive* live = nullptr,
                   const FarmHooks& hooks = {});

// Checks `config` as RunFarm does (throws ConfigError), without running anything.
void ValidateFarmConfig(const proto::FarmConfig& config);

// The report as its result message (proto/results.proto FarmResult) and as one line of JSON.
proto::FarmResult FarmMessage(const FarmReport& report);
std::string FarmJson(const FarmReport& report);
std::string FarmSummary(const FarmReport& report);
// The latency distribution (percentile plot, log-scaled tail) overall and per robot kind.
std::string LatencySvg(const FarmReport& report);

}  // namespace morphd::farm
