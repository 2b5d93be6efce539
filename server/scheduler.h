// The scheduler. A BatchScheduler is one shard: the one owner of its batch (a models::Workspace)
// and its thread. Scheduler (at the end) is what the server holds: scheduler.shards of them,
// each robot's requests going to the shard its session was given at set-up (the one with the
// fewest live sessions), so that the batching uses one core per shard. Within a shard:
// continuous batching per denoising step: every iteration advances all in-flight rows together
// in one StepRows call, each row with its own robot's conditioning and its own step index;
// requests waiting in the queue join at the next iteration; finished rows are answered at once.
//
// Deadlines (the rule: server/scheduler_rule.h, in words in server/README.md): at each step
// boundary the scheduler predicts each row's finish time from the measured per-iteration cost
// at the current batch size (calibrated at start-up, kept up to date online, stalls counted
// apart) and shortens a row to the DDIM steps that fit (models::ShortenRow, answered
// ACTION_DEGRADED) only when that prediction says it would miss. A waiting request joins at
// the boundary that keeps every row in time; one that can no longer get its full steps joins
// shortened; one that cannot even get min_steps is answered ACTION_DEADLINE_EXCEEDED; one that
// finds the queue full is refused at once (Submit returns false, the caller answers
// ACTION_SHED). Never silent.
//
// Hot reload: Reload() hands over a new policy; the scheduler stops admitting, finishes the
// in-flight rows on the old policy (at most one request time), swaps, rebuilds the workspace
// and carries on; queued requests wait and are served by the new policy.
//
// Thread-safety: Submit, Reload, Stop and the accessors may be called from any thread. The
// workspace and the rows are touched only by the scheduler's own thread. Throws ConfigError
// (proto/textproto.h) from the constructor on a bad SchedulerConfig.
#pragma once

#include <asio/ip/udp.hpp>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "models/policy.h"
#include "proto/observation.h"
#include "proto/server.pb.h"
#include "proto/wire.pb.h"
#include "server/metrics.h"
#include "server/scheduler_rule.h"
#include "server/session.h"

namespace morphd::server {

using Clock = std::chrono::steady_clock;

// One validated observation on its way to a row.
struct Request {
  std::shared_ptr<Session> session;
  uint64_t sequence = 0;
  uint64_t client_send_time_us = 0;
  obs::PolicyInput input;  // profile filled from the session
  Clock::time_point received;
  Clock::time_point deadline;
  asio::ip::udp::endpoint reply_to;
};

// Where answers go (the data plane). Must be callable from any thread.
class ReplySink {
 public:
  virtual ~ReplySink() = default;
  virtual void SendAction(const Session& session, const asio::ip::udp::endpoint& to,
                          const proto::Action& action) = 0;
};

// The sampler options a full-quality request gets from `config` for `policy` (seed 0; the
// scheduler sets seed = wire::RequestSeed(session, sequence)). Throws ConfigError.
models::SampleOptions ResolveSampleOptions(const proto::SchedulerConfig& config,
                                           const models::Policy& policy);

class BatchScheduler {
 public:
  BatchScheduler(const proto::SchedulerConfig& config, std::shared_ptr<const models::Policy> policy,
            Metrics* metrics, ReplySink* sink);
  ~BatchScheduler();
  BatchScheduler(const BatchScheduler&) = delete;
  BatchScheduler& operator=(const BatchScheduler&) = delete;

  // Called on the scheduler thread after a reload took effect (identity of the new model);
  // Scheduler counts the reload in the metrics when every shard has swapped.
  void SetReloadCallback(std::function<void(const std::string&)> cb) { on_reload_ = std::move(cb); }
  void Start();
  // Takes the request unless the queue is full (then returns false and leaves `r` intact).
  bool Submit(Request& r);
  // Replaces the policy between iterations. Throws ConfigError when the current config does
  // not fit the new policy (e.g. DDPM steps != its K); the old policy then keeps serving.
  void Reload(std::shared_ptr<const models::Policy> policy);
  // Finishes the in-flight rows, answers waiting requests ACTION_SHUTTING_DOWN, joins. Idempotent.
  void Stop();

  std::shared_ptr<const models::Policy> policy() const;
  models::SampleOptions options() const;  // full-quality options of the serving policy
  int max_batch() const { return max_batch_; }
  int in_flight() const { return in_flight_.load(std::memory_order_relaxed); }
  int queued() const;
  // Rows answered with an action so far (OK or DEGRADED), of this shard.
  uint64_t rows_answered() const { return answered_.load(std::memory_order_relaxed); }
  // Liveness: the scheduler thread stamps this at least every 100 ms while it runs (waiting
  // idle or batching); 0 before Start and after Stop. Steady clock, us since its epoch.
  int64_t last_beat_us() const { return beat_us_.load(std::memory_order_relaxed); }
  // Predicted duration of one iteration with `rows` rows, us (after the online scaling).
  double PredictIterationUs(int rows) const;
  // Decisions so far: requests held at a boundary (kWait, counted once per boundary), requests
  // that joined shortened, rows in flight shortened, iterations counted as stalls; rows kept on
  // their full schedule though predicted to miss (deferred, once per row: PlanRow's
  // late_stride) and of those the ones that finished with every step (deferred_whole).
  struct Decisions {
    uint64_t held = 0, joined_shortened = 0, rows_shortened = 0, stalls = 0;
    uint64_t multi_thread_iterations = 0;  // iterations that used the workspace's helpers
    uint64_t deferred = 0, deferred_whole = 0;
    // The decisions taken since `before` (an earlier reading of the same scheduler).
    Decisions Since(const Decisions& before) const {
      return {held - before.held, joined_shortened - before.joined_shortened,
              rows_shortened - before.rows_shortened, stalls - before.stalls,
              multi_thread_iterations - before.multi_thread_iterations,
              deferred - before.deferred, deferred_whole - before.deferred_whole};
    }
    Decisions& operator+=(const Decisions& o) {
      held += o.held, joined_shortened += o.joined_shortened, rows_shortened += o.rows_shortened;
      stalls += o.stalls, multi_thread_iterations += o.multi_thread_iterations;
      deferred += o.deferred, deferred_whole += o.deferred_whole;
      return *this;
    }
  };
  Decisions decisions() const;

 private:
  struct Row {
    Request req;
    bool active = false;
    bool degraded = false;
    bool deferred = false;  // kept on its full schedule at a boundary that predicted a miss
    int steps_done = 0;
    Clock::time_point started;
  };
  void Loop();
  void SwapPolicy(std::shared_ptr<const models::Policy> p);
  void Calibrate();
  void Publish();  // copies the cost table for other threads
  void Admit(Clock::time_point now);
  void Plan(Clock::time_point now);
  void FinishDone();
  void Answer(const Request& r, proto::ActionStatus status, const std::string& detail);
  bool PopQueued(Request* out);  // under mutex_
  void SetInFlight(int n);       // in_flight_ and this shard's part of the metrics gauge

  proto::SchedulerConfig config_;
  Metrics* metrics_;
  ReplySink* sink_;
  std::function<void(const std::string&)> on_reload_;
  const int max_batch_;

  // Owned by the scheduler thread (set up before Start, then only there).
  std::shared_ptr<const models::Policy> policy_;
  models::SampleOptions options_;
  std::unique_ptr<models::Workspace> workspace_;
  std::vector<Row> rows_;
  std::vector<int> active_;     // row indices in flight
  std::vector<int> free_rows_;  // row indices free
  // Per-iteration cost by batch size, learnt online: [0] StepRows on this thread alone, [1] with
  // the workspace's helpers (scheduler.threads > 1, batches of >= 32 rows). Each iteration uses
  // the one predicted faster; every kExplore-th iteration of a batch-size bucket tries the other
  // so that both stay measured. So two threads are used only where they measured faster.
  static constexpr int kExplore = 32;
  IterationCost cost_[2];
  int threads_ = 1;
  std::vector<uint32_t> explore_;   // per batch size
  uint64_t multi_thread_iterations_ = 0;
  int ChooseThreads(int rows);      // 1 or threads_
  double IterUs(int rows) const;    // the prediction the rule uses: the faster mode's
  RuleParams rule_;
  int full_steps_ = 1;           // steps of a full-quality reply
  double begin_us_ = 50;         // calibrated BeginRow time, us
  // Published for other threads (PredictIterationUs, decisions()).
  mutable std::mutex published_mu_;
  std::vector<double> published_iter_us_;  // [b]: IterationUs(b) at the last publication
  uint64_t published_stalls_ = 0, published_multi_ = 0;
  int since_publish_ = 0;
  std::atomic<uint64_t> held_{0}, joined_shortened_{0}, rows_shortened_{0};
  std::atomic<uint64_t> deferred_{0}, deferred_whole_{0};
  std::atomic<uint64_t> answered_{0};

  // Shared with the submitting threads, under mutex_.
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  std::vector<Request> ring_;  // preallocated queue of queue_limit slots
  size_t ring_head_ = 0, ring_count_ = 0;
  std::shared_ptr<const models::Policy> pending_policy_;
  std::shared_ptr<const models::Policy> serving_;  // what policy() returns
  models::SampleOptions serving_options_;
  bool stop_ = false;

  std::atomic<int> in_flight_{0};
  std::atomic<int64_t> beat_us_{0};
  std::thread thread_;
};

// The server's scheduler: `shards` BatchSchedulers (SchedulerConfig.shards; 0 = one per CPU
// the process may use), each with its own thread, workspace of max_batch rows and queue of
// queue_limit, serving the sessions AssignShard gave it (the shard with the fewest sessions at
// set-up). The shards share nothing but the policy and the metrics, so capacity grows with
// cores; each shard keeps the single-shard deadline rule above over its own rows. Same
// interface as one shard: accessors sum (in_flight, queued, decisions) or take the oldest
// (last_beat_us); a reload goes to every shard and the callback runs once, when the last shard
// has swapped.
// Thread-safety and errors as BatchScheduler.
class Scheduler {
 public:
  Scheduler(const proto::SchedulerConfig& config, std::shared_ptr<const models::Policy> policy,
            Metrics* metrics, ReplySink* sink);
  ~Scheduler();
  Scheduler(const Scheduler&) = delete;
  Scheduler& operator=(const Scheduler&) = delete;
  using Decisions = BatchScheduler::Decisions;

  void SetReloadCallback(std::function<void(const std::string&)> cb);
  void Start();
  // The shard a new session's requests go to: the one with the fewest live sessions (the
  // lowest index on a tie), so that shards whose robots left fill up first. The lease counts
  // the session there while it lives; store it in Session::shard_lease.
  std::shared_ptr<const ShardLease> AssignShard() const;
  int sessions_on(int shard) const;  // live sessions holding a lease on that shard
  // To the shard of r.session (shard index modulo shards()).
  bool Submit(Request& r);
  void Reload(std::shared_ptr<const models::Policy> policy);
  void Stop();

  int shards() const { return static_cast<int>(shards_.size()); }
  BatchScheduler& shard(int i) { return *shards_[i]; }
  std::shared_ptr<const models::Policy> policy() const { return shards_[0]->policy(); }
  models::SampleOptions options() const { return shards_[0]->options(); }
  int max_batch() const { return shards_[0]->max_batch(); }  // per shard
  int in_flight() const;
  int queued() const;
  int64_t last_beat_us() const;  // the oldest beat of the shards (0 if one is not running)
  double PredictIterationUs(int rows) const { return shards_[0]->PredictIterationUs(rows); }
  Decisions decisions() const;

 private:
  Metrics* metrics_;
  std::vector<std::unique_ptr<BatchScheduler>> shards_;
  std::function<void(const std::string&)> on_reload_;
  std::mutex reload_mu_;
  std::vector<std::pair<std::string, int>> swapped_;  // identity, shards swapped to it
  std::shared_ptr<ShardLease::Counts> sessions_on_;  // per shard, moved by the leases
  mutable std::mutex assign_mu_;  // one choice at a time (two set-ups never pick the same low)
};

// What scheduler.shards resolves to: itself when >= 1, else the CPUs this process may run on
// (sched_getaffinity), at least 1. Throws ConfigError when negative or over 64.
int ResolveShards(const proto::SchedulerConfig& config);

}  // namespace morphd::server
