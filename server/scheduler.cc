#include "server/scheduler.h"

#include <sched.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "proto/logging.h"
#include "proto/textproto.h"
#include "proto/wire.h"

namespace morphd::server {
namespace {

double Us(Clock::duration d) { return std::chrono::duration<double, std::micro>(d).count(); }

uint32_t UsU32(Clock::duration d) {
  const double us = Us(d);
  return us <= 0 ? 0u : static_cast<uint32_t>(std::min(us, 4.0e9));
}

}  // namespace

models::SampleOptions ResolveSampleOptions(const proto::SchedulerConfig& c,
                                           const models::Policy& policy) {
  const auto kind = models::SamplerFromName(c.sampler());
  if (!kind)
    throw ConfigError("scheduler.sampler must be 'ddpm' or 'ddim', got '" + c.sampler() + "'");
  try {
    return models::ResolveSampleOptions(policy, *kind, c.steps(), c.eta(), c.warm_start_steps());
  } catch (const std::invalid_argument& e) {
    throw ConfigError(std::string("scheduler.") + e.what());
  }
}

BatchScheduler::BatchScheduler(const proto::SchedulerConfig& config,
                     std::shared_ptr<const models::Policy> policy, Metrics* metrics,
                     ReplySink* sink)
    : config_(config), metrics_(metrics), sink_(sink), max_batch_(config.max_batch()) {
  if (max_batch_ < 1 || max_batch_ > 4096)
    throw ConfigError("scheduler.max_batch must be in 1..4096, got " + std::to_string(max_batch_));
  if (config.queue_limit() < 1)
    throw ConfigError("scheduler.queue_limit must be >= 1, got " +
                      std::to_string(config.queue_limit()));
  if (config.threads() < 1 || config.threads() > 64)
    throw ConfigError("scheduler.threads must be in 1..64, got " + std::to_string(config.threads()));
  if (!(config.deadline_ms() > 0 && config.deadline_ms() <= 10000))
    throw ConfigError("scheduler.deadline_ms must be in (0, 10000], got " +
                      std::to_string(config.deadline_ms()));
  if (config.min_steps() < 1)
    throw ConfigError("scheduler.min_steps must be >= 1, got " + std::to_string(config.min_steps()));
  if (!(config.safety_factor() >= 1.0 && config.safety_factor() <= 10.0))
    throw ConfigError("scheduler.safety_factor must be in [1, 10], got " +
                      std::to_string(config.safety_factor()));
  if (!(config.reserve_ms() >= 0 && config.reserve_ms() < config.deadline_ms()))
    throw ConfigError("scheduler.reserve_ms must be in [0, deadline_ms), got " +
                      std::to_string(config.reserve_ms()));
  if (!(config.late_shortening_stride() >= 1.0 && config.late_shortening_stride() <= 60.0))
    throw ConfigError("scheduler.late_shortening_stride must be in [1, 60], got " +
                      std::to_string(config.late_shortening_stride()));
  if (!policy) throw ConfigError("scheduler: no policy");
  rule_.safety = config.safety_factor();
  rule_.reserve_us = config.reserve_ms() * 1000.0;
  rule_.min_steps = config.min_steps();
  rule_.degrade = config.degrade();
  rule_.late_stride = config.late_shortening_stride();
  threads_ = config.threads();
  options_ = ResolveSampleOptions(config_, *policy);
  ring_.resize(config.queue_limit());
  rows_.resize(max_batch_);
  active_.reserve(max_batch_);
  free_rows_.reserve(max_batch_);
  SwapPolicy(std::move(policy));
}

BatchScheduler::~BatchScheduler() { Stop(); }

void BatchScheduler::Start() {
  thread_ = std::thread([this] { Loop(); });
  // Return once the loop has stamped its first beat, so that a server is live (/healthz) as
  // soon as Start returns; a loaded machine could otherwise answer 503 "scheduler thread not
  // running" right after start (seen in CI). Bounded: a thread that does not start in 5 s is
  // what /healthz then reports.
  const auto until = Clock::now() + std::chrono::seconds(5);
  while (beat_us_.load(std::memory_order_relaxed) == 0 && Clock::now() < until)
    std::this_thread::sleep_for(std::chrono::microseconds(200));
}

bool BatchScheduler::Submit(Request& r) {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    if (stop_ || ring_count_ == ring_.size()) return false;
    ring_[(ring_head_ + ring_count_) % ring_.size()] = std::move(r);
    ++ring_count_;
    metrics_->queued.fetch_add(1, std::memory_order_relaxed);
  }
  cv_.notify_one();
  return true;
}

bool BatchScheduler::PopQueued(Request* out) {
  if (ring_count_ == 0) return false;
  *out = std::move(ring_[ring_head_]);
  ring_[ring_head_].session.reset();
  ring_head_ = (ring_head_ + 1) % ring_.size();
  --ring_count_;
  metrics_->queued.fetch_sub(1, std::memory_order_relaxed);
  return true;
}

void BatchScheduler::SetInFlight(int n) {
  // The metrics gauge is shared by every shard of a pool: it moves by this shard's change.
  const int before = in_flight_.exchange(n, std::memory_order_relaxed);
  metrics_->in_flight.fetch_add(n - before, std::memory_order_relaxed);
}

int BatchScheduler::queued() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return static_cast<int>(ring_count_);
}

void BatchScheduler::Reload(std::shared_ptr<const models::Policy> p) {
  if (!p) throw ConfigError("reload: no policy");
  ResolveSampleOptions(config_, *p);  // throws if the config does not fit
  {
    std::lock_guard<std::mutex> lock(mutex_);
    pending_policy_ = std::move(p);
  }
  cv_.notify_one();
}

void BatchScheduler::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  cv_.notify_one();
  if (thread_.joinable()) thread_.join();
}

std::shared_ptr<const models::Policy> BatchScheduler::policy() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return serving_;
}

models::SampleOptions BatchScheduler::options() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return serving_options_;
}

double BatchScheduler::PredictIterationUs(int rows) const {
  std::lock_guard<std::mutex> lock(published_mu_);
  if (published_iter_us_.size() < 2) return 0;
  rows = std::clamp(rows, 1, static_cast<int>(published_iter_us_.size()) - 1);
  return published_iter_us_[rows];
}

BatchScheduler::Decisions BatchScheduler::decisions() const {
  Decisions d;
  d.held = held_.load(std::memory_order_relaxed);
  d.joined_shortened = joined_shortened_.load(std::memory_order_relaxed);
  d.rows_shortened = rows_shortened_.load(std::memory_order_relaxed);
  d.deferred = deferred_.load(std::memory_order_relaxed);
  d.deferred_whole = deferred_whole_.load(std::memory_order_relaxed);
  std::lock_guard<std::mutex> lock(published_mu_);
  d.stalls = published_stalls_;
  d.multi_thread_iterations = published_multi_;
  return d;
}

int BatchScheduler::ChooseThreads(int rows) {
  if (threads_ <= 1 || rows < 32) return 1;
  const int fast = cost_[1].StepUs(rows) < cost_[0].StepUs(rows) ? 1 : 0;
  const bool explore = ++explore_[rows] % kExplore == 0;
  return (explore ? 1 - fast : fast) ? threads_ : 1;
}

double BatchScheduler::IterUs(int rows) const {
  const double one = cost_[0].IterationUs(rows);
  if (threads_ <= 1 || rows < 32) return one;
  return std::min(one, cost_[1].IterationUs(rows));
}

void BatchScheduler::Publish() {
  std::lock_guard<std::mutex> lock(published_mu_);
  published_iter_us_.resize(max_batch_ + 1);
  for (int b = 1; b <= max_batch_; ++b) published_iter_us_[b] = IterUs(b);
  published_stalls_ = cost_[0].stalls() + cost_[1].stalls();
  published_multi_ = multi_thread_iterations_;
}

void BatchScheduler::SwapPolicy(std::shared_ptr<const models::Policy> p) {
  // Only with no row in flight: the workspace is tied to its policy.
  options_ = ResolveSampleOptions(config_, *p);
  full_steps_ = p->is_diffusion() ? options_.steps : 1;
  workspace_.reset();
  workspace_ = std::make_unique<models::Workspace>(*p, max_batch_, config_.threads());
  policy_ = std::move(p);
  free_rows_.clear();
  for (int i = max_batch_ - 1; i >= 0; --i) free_rows_.push_back(i);
  active_.clear();
  Calibrate();
  std::lock_guard<std::mutex> lock(mutex_);
  serving_ = policy_;
  serving_options_ = options_;
}

void BatchScheduler::Calibrate() {
  // Time one StepRows pass at batch sizes 1, 2, 4, ... max_batch (best of 3) and BeginRow, on
  // a neutral input; interpolate linearly in between. Takes a few ms.
  obs::PolicyInput in;
  for (int j = 0; j < obs::kHistoryLength; ++j) in.history[j * obs::kStepDim + 2] = -1.f;
  in.profile = {0.4f, 0.13f, 0.08f, 0.23f, 0.24f, 4.8f, 0.51f, 0.89f, 0.16f};
  std::vector<int> sizes;
  for (int b = 1; b < max_batch_; b *= 2) sizes.push_back(b);
  sizes.push_back(max_batch_);
  std::vector<int> rows;
  std::vector<double> measured[2];
  measured[0].resize(sizes.size());
  measured[1].resize(sizes.size());
  models::SampleOptions o = options_;
  double begin_best = 1e18;
  for (size_t si = 0; si < sizes.size(); ++si) {
    const int b = sizes[si];
    for (int mode = 0; mode < (threads_ > 1 ? 2 : 1); ++mode) {
      rows.clear();
      for (int r = 0; r < b; ++r) {
        const auto t0 = Clock::now();
        o.seed = r;
        models::BeginRow(*policy_, *workspace_, r, in, o);
        begin_best = std::min(begin_best, Us(Clock::now() - t0));
        rows.push_back(r);
      }
      double best = 1e18;
      for (int rep = 0; rep < 4; ++rep) {
        const auto t0 = Clock::now();
        models::StepRows(*policy_, *workspace_, rows, mode ? threads_ : 1);
        if (rep > 0) best = std::min(best, Us(Clock::now() - t0));
      }
      measured[mode][si] = best;
    }
    if (threads_ <= 1) measured[1][si] = measured[0][si];
  }
  std::vector<double> base_us[2];
  for (int mode = 0; mode < 2; ++mode) {
    base_us[mode].assign(max_batch_ + 1, 0.0);
    for (int b = 1; b <= max_batch_; ++b) {
      size_t i = 0;
      while (i + 1 < sizes.size() && sizes[i + 1] < b) ++i;
      if (sizes[i] >= b || i + 1 >= sizes.size()) {
        base_us[mode][b] = measured[mode][i];
      } else {
        const double f = double(b - sizes[i]) / double(sizes[i + 1] - sizes[i]);
        base_us[mode][b] =
            measured[mode][i] + f * (measured[mode][i + 1] - measured[mode][i]);
      }
    }
    cost_[mode].Reset(base_us[mode]);
  }
  explore_.assign(max_batch_ + 1, 0);
  begin_us_ = begin_best;
  Publish();
  std::string table;
  for (size_t si = 0; si < sizes.size(); ++si) {
    char cell[32];
    if (threads_ > 1)
      std::snprintf(cell, sizeof cell, " %d:%.0f/%.0f", sizes[si], measured[0][si], measured[1][si]);
    else
      std::snprintf(cell, sizeof cell, " %d:%.0f", sizes[si], measured[0][si]);
    table.append(cell);
  }
  log::Get("scheduler")->debug("StepRows us by rows:{}", table);
  log::Get("scheduler")
      ->info("calibrated {}: BeginRow {:.0f} us, StepRows {:.0f} us at 1 row, {:.0f} us at {} rows",
             policy_->identity(), begin_us_, base_us[0][1], base_us[0][max_batch_], max_batch_);
}

void BatchScheduler::Answer(const Request& r, proto::ActionStatus status, const std::string& detail) {
  proto::Action a;
  a.set_sequence(r.sequence);
  a.set_status(status);
  a.set_client_send_time_us(r.client_send_time_us);
  a.set_queue_us(UsU32(Clock::now() - r.received));
  if (!detail.empty()) a.set_detail(detail);
  if (status == proto::ACTION_SHED || status == proto::ACTION_DEADLINE_EXCEEDED)
    r.session->shed.fetch_add(1, std::memory_order_relaxed);
  metrics_->CountReply(status);
  sink_->SendAction(*r.session, r.reply_to, a);
}

void BatchScheduler::Admit(Clock::time_point now) {
  // The rows in flight, as the per-iteration time they tolerate (scheduler_rule.h).
  // A row left on its full schedule though predicted to miss (PlanRow's deferral,
  // late_stride > 1) counts with the steps it is sure to get, as if it had been shortened.
  Tolerance tol(rule_);
  const double iter_now = IterUs(std::max(static_cast<int>(active_.size()), 1));
  for (int row : active_) {
    const double left = Us(rows_[row].req.deadline - now);
    const int remaining = models::RemainingSteps(*workspace_, row);
    tol.Add(left, rule_.late_stride > 1 ? FitSteps(left, remaining, iter_now, rule_) : remaining);
  }
  while (!free_rows_.empty()) {
    Request req;
    AdmitDecision d{};
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (ring_count_ == 0) break;
      now = Clock::now();
      const int b = static_cast<int>(active_.size());
      d = DecideAdmit(Us(ring_[ring_head_].deadline - now), full_steps_, begin_us_,
                      IterUs(std::max(b, 1)), IterUs(b + 1), tol, rule_);
      if (d.what == Admission::kWait) {
        held_.fetch_add(1, std::memory_order_relaxed);
        break;
      }
      PopQueued(&req);
    }
    if (d.what == Admission::kRefuse) {
      // Say so now rather than late: not even min_steps fit before its deadline.
      Answer(req, proto::ACTION_DEADLINE_EXCEEDED,
             "waited " + std::to_string(static_cast<int>(Us(now - req.received))) +
                 " us for a row; no time left for its steps");
      continue;
    }
    const int row = free_rows_.back();
    models::SampleOptions o = options_;
    o.seed = wire::RequestSeed(req.session->id, req.sequence);
    Row& r = rows_[row];
    r.started = Clock::now();
    metrics_->queue_seconds.Observe(Us(r.started - req.received) * 1e-6);
    try {
      models::BeginRow(*policy_, *workspace_, row, req.input, o);
    } catch (const std::exception& e) {
      Answer(req, proto::ACTION_INVALID_OBSERVATION, std::string("policy refused input: ") + e.what());
      continue;
    }
    r.degraded = false;
    if (d.what == Admission::kJoinShortened) {
      models::ShortenRow(*policy_, *workspace_, row, d.steps);
      r.degraded = true;
      joined_shortened_.fetch_add(1, std::memory_order_relaxed);
    }
    free_rows_.pop_back();
    tol.Add(Us(req.deadline - now),
            d.deferred_to > 0 ? d.deferred_to : models::RemainingSteps(*workspace_, row));
    r.deferred = d.deferred_to > 0;
    if (r.deferred) deferred_.fetch_add(1, std::memory_order_relaxed);
    r.req = std::move(req);
    r.active = true;
    r.steps_done = 0;
    active_.push_back(row);
  }
  SetInFlight(static_cast<int>(active_.size()));
}

void BatchScheduler::Plan(Clock::time_point now) {
  if (!rule_.degrade) return;
  const double iter = IterUs(static_cast<int>(active_.size()));
  for (int row : active_) {
    Row& r = rows_[row];
    const int remaining = models::RemainingSteps(*workspace_, row);
    const double left = Us(r.req.deadline - now);
    const int keep = PlanRow(left, remaining, iter, rule_, !r.degraded);
    if (keep >= remaining) {
      if (!r.deferred && !r.degraded && FitSteps(left, remaining, iter, rule_) < remaining) {
        r.deferred = true;  // kept on its full schedule though predicted to miss
        deferred_.fetch_add(1, std::memory_order_relaxed);
      }
      continue;
    }
    models::ShortenRow(*policy_, *workspace_, row, keep);
    r.degraded = true;
    rows_shortened_.fetch_add(1, std::memory_order_relaxed);
  }
}

void BatchScheduler::FinishDone() {
  const int batch = static_cast<int>(active_.size());
  for (size_t i = 0; i < active_.size();) {
    const int row = active_[i];
    Row& r = rows_[row];
    if (models::RemainingSteps(*workspace_, row) > 0) {
      ++i;
      continue;
    }
    // Answer at once
    proto::Action a;
    a.set_sequence(r.req.sequence);
    a.set_client_send_time_us(r.req.client_send_time_us);
    std::array<float, obs::kActionDim> act;
    const bool ok = models::ReadAction(*policy_, *workspace_, row, act);
    Session& s = *r.req.session;
    if (ok) {
      a.set_status(r.degraded ? proto::ACTION_DEGRADED : proto::ACTION_OK);
      for (float v : act) a.add_joint_targets(v);
      s.actions.fetch_add(1, std::memory_order_relaxed);
      answered_.fetch_add(1, std::memory_order_relaxed);
      if (r.degraded) s.degraded.fetch_add(1, std::memory_order_relaxed);
      if (r.deferred && !r.degraded) deferred_whole_.fetch_add(1, std::memory_order_relaxed);
    } else {
      a.set_status(proto::ACTION_NON_FINITE);
      a.set_detail("the sampled action was not finite");
      s.invalid.fetch_add(1, std::memory_order_relaxed);
    }
    a.set_steps_used(static_cast<uint32_t>(r.steps_done));
    a.set_batch_rows(static_cast<uint32_t>(batch));
    const auto now = Clock::now();
    a.set_queue_us(UsU32(r.started - r.req.received));
    a.set_compute_us(UsU32(now - r.started));
    metrics_->CountReply(a.status());
    sink_->SendAction(s, r.req.reply_to, a);
    const auto sent = Clock::now();
    metrics_->compute_seconds.Observe(Us(sent - r.started) * 1e-6);
    metrics_->total_seconds.Observe(Us(sent - r.req.received) * 1e-6);
    metrics_->steps_used.Observe(r.steps_done);
    if (sent > r.req.deadline) metrics_->deadline_misses.fetch_add(1, std::memory_order_relaxed);
    // Free the row
    r.active = false;
    r.req.session.reset();
    free_rows_.push_back(row);
    active_[i] = active_.back();
    active_.pop_back();
  }
  SetInFlight(static_cast<int>(active_.size()));
}

void BatchScheduler::Loop() {
  auto logger = log::Get("scheduler");
  const auto beat = [this] {
    beat_us_.store(std::chrono::duration_cast<std::chrono::microseconds>(
                       Clock::now().time_since_epoch()).count(),
                   std::memory_order_relaxed);
  };
  while (true) {
    std::shared_ptr<const models::Policy> next;
    bool stopping = false;
    beat();
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (active_.empty() && ring_count_ == 0 && since_publish_ > 0) {
        since_publish_ = 0;  // going idle: let other threads see what was learnt
        lock.unlock();
        Publish();
        lock.lock();
      }
      // Idle: wake every 100 ms to stamp the liveness beat (/healthz)
      while (active_.empty() && !(stop_ || ring_count_ > 0 || pending_policy_)) {
        cv_.wait_for(lock, std::chrono::milliseconds(100));
        beat();
      }
      stopping = stop_;
      if (pending_policy_ && active_.empty()) next = std::move(pending_policy_);
    }
    const auto iteration_start = Clock::now();
    if (next) {
      const std::string old_id = policy_->identity();
      SwapPolicy(std::move(next));
      logger->info("model reloaded: {} -> {}", old_id, policy_->identity());
      if (on_reload_) on_reload_(policy_->identity());
    }
    bool reload_waiting = false;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      reload_waiting = pending_policy_ != nullptr;
    }
    if (stopping) {
      // Drain: answer what waits, finish what runs.
      Request req;
      while (true) {
        {
          std::lock_guard<std::mutex> lock(mutex_);
          if (!PopQueued(&req)) break;
        }
        Answer(req, proto::ACTION_SHUTTING_DOWN, "server shutting down");
      }
      if (active_.empty()) break;
    } else if (!reload_waiting) {
      Admit(Clock::now());
    }
    if (active_.empty()) continue;
    Plan(Clock::now());
    // One batched pass over every in-flight row
    const int b = static_cast<int>(active_.size());
    const int threads = ChooseThreads(b);
    const auto t0 = Clock::now();
    models::StepRows(*policy_, *workspace_, active_, threads);
    const auto t1 = Clock::now();
    if (threads > 1) ++multi_thread_iterations_;
    for (int row : active_) ++rows_[row].steps_done;
    metrics_->iterations.fetch_add(1, std::memory_order_relaxed);
    metrics_->row_steps.fetch_add(b, std::memory_order_relaxed);
    metrics_->batch_rows.Observe(b);
    FinishDone();
    // What this iteration cost, boundary to boundary: the step at b rows, and the rest.
    const auto t2 = Clock::now();
    cost_[threads > 1 ? 1 : 0].Observe(b, Us(t1 - t0), Us(t2 - iteration_start) - Us(t1 - t0));
    if (++since_publish_ >= 64) {
      since_publish_ = 0;
      Publish();
    }
  }
  SetInFlight(0);
  beat_us_.store(0);
}

int ResolveShards(const proto::SchedulerConfig& config) {
  const int asked = config.shards();
  if (asked < 0 || asked > 64)
    throw ConfigError("scheduler.shards must be in 0..64 (0 = one per CPU), got " +
                      std::to_string(asked));
  if (asked > 0) return asked;
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) != 0) return 1;
  return std::clamp(CPU_COUNT(&set), 1, 64);
}

Scheduler::Scheduler(const proto::SchedulerConfig& config,
                     std::shared_ptr<const models::Policy> policy, Metrics* metrics,
                     ReplySink* sink)
    : metrics_(metrics) {
  const int n = ResolveShards(config);
  sessions_on_ = std::make_shared<ShardLease::Counts>(static_cast<size_t>(n));
  shards_.reserve(n);
  for (int i = 0; i < n; ++i)
    shards_.push_back(std::make_unique<BatchScheduler>(config, policy, metrics, sink));
  for (auto& s : shards_)
    s->SetReloadCallback([this](const std::string& identity) {
      // Runs on each shard's thread after its swap; tell the robots once, when every shard
      // serves the new model (a shard that skipped an identity, two reloads in a row,
      // completes only the later one).
      std::function<void(const std::string&)> cb;
      {
        std::lock_guard<std::mutex> lock(reload_mu_);
        auto it = std::find_if(swapped_.begin(), swapped_.end(),
                               [&](const auto& e) { return e.first == identity; });
        if (it == swapped_.end()) it = swapped_.insert(swapped_.end(), {identity, 0});
        if (++it->second < shards()) return;
        swapped_.erase(it);
        cb = on_reload_;
      }
      metrics_->model_reloads.fetch_add(1, std::memory_order_relaxed);
      if (cb) cb(identity);
    });
}

Scheduler::~Scheduler() { Stop(); }

void Scheduler::SetReloadCallback(std::function<void(const std::string&)> cb) {
  std::lock_guard<std::mutex> lock(reload_mu_);
  on_reload_ = std::move(cb);
}

void Scheduler::Start() {
  for (auto& s : shards_) s->Start();
}

std::shared_ptr<const ShardLease> Scheduler::AssignShard() const {
  std::lock_guard<std::mutex> lock(assign_mu_);
  size_t best = 0;
  for (size_t i = 1; i < sessions_on_->size(); ++i)
    if ((*sessions_on_)[i].load(std::memory_order_relaxed) <
        (*sessions_on_)[best].load(std::memory_order_relaxed))
      best = i;
  return std::make_shared<const ShardLease>(sessions_on_, static_cast<int>(best));
}

int Scheduler::sessions_on(int shard) const {
  return (*sessions_on_)[static_cast<size_t>(shard)].load(std::memory_order_relaxed);
}

bool Scheduler::Submit(Request& r) {
  const size_t i = r.session ? static_cast<size_t>(r.session->shard()) % shards_.size() : 0;
  return shards_[i]->Submit(r);
}

void Scheduler::Reload(std::shared_ptr<const models::Policy> policy) {
  // The first shard checks the config against the new policy and throws before any shard
  // changes; the others then take the same check.
  for (auto& s : shards_) s->Reload(policy);
}

void Scheduler::Stop() {
  for (auto& s : shards_) s->Stop();
}

int Scheduler::in_flight() const {
  int n = 0;
  for (const auto& s : shards_) n += s->in_flight();
  return n;
}

int Scheduler::queued() const {
  int n = 0;
  for (const auto& s : shards_) n += s->queued();
  return n;
}

int64_t Scheduler::last_beat_us() const {
  int64_t oldest = 0;
  for (const auto& s : shards_) {
    const int64_t b = s->last_beat_us();
    if (b == 0) return 0;
    oldest = oldest == 0 ? b : std::min(oldest, b);
  }
  return oldest;
}

Scheduler::Decisions Scheduler::decisions() const {
  Decisions d;
  for (const auto& s : shards_) d += s->decisions();
  return d;
}

}  // namespace morphd::server
