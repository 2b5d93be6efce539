// The farm's run: the robots (world, daemon, session, faulty link), their clocks, the
// accounting of every exchange, and the report. The config is read in farm_config.cc, the
// server side is farm_server.cc, the faults farm_link.cc, the output farm_report.cc.
#include "sim/farm/farm.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <mutex>
#include <random>
#include <thread>

#include "clients/backend.h"
#include "clients/robot_daemon.h"
#include "clients/session.h"
#include "proto/gait.h"
#include "proto/logging.h"
#include "proto/robot.h"
#include "proto/textproto.h"
#include "sim/farm/farm_internal.h"
#include "sim/farm/farm_link.h"
#include "sim/farm/farm_world.h"

namespace morphd::farm {
namespace {

using clients::MonotonicSeconds;

void SleepUntil(double t) {
  const double left = t - MonotonicSeconds();
  if (left > 0) std::this_thread::sleep_for(std::chrono::duration<double>(left));
}

// One simulated robot with its daemon and session.
struct FarmRobot {
  FarmRobotReport report;
  proto::RobotDescription desc;
  proto::RobotDaemonConfig daemon_config;
  std::vector<Segment> commands;
  std::unique_ptr<FarmWorld> world;  // also the daemon's backend
  std::unique_ptr<clients::ClientSession> session;
  std::unique_ptr<FaultyLink> link;  // the session's socket with the faults (farm_link.h)
  std::unique_ptr<clients::RobotDaemon> daemon;
  double phase_s = 0;          // realtime: offset of the daemon's ticks
  LatencyHistogram world_lag, tick_lag;  // us
  clients::SafetyState last_state = clients::SafetyState::kStandUp;  // after the last tick
  // 50 Hz log state
  double clock = 0;  // reference gait clock in [0, 1)
  Eigen::Vector3d start_pos = Eigen::Vector3d::Zero();  // (3) m, world, at the first tick
  size_t segment = 0;
  bool command_set = false;  // the daemon has been told segment 0's command
  FarmLive* live = nullptr;  // RunFarm's live counts (may be null)
  bool record_timeline = false;
};

// The 50 Hz log entry of this tick (the state the daemon reads now).
void LogTick(FarmRobot& r, double dt) {
  const Segment& cs = r.commands[r.segment];
  eval::TickRecord t;
  // What the daemon tells the policy (UpdateCommand ran first), not what the farm meant to.
  t.command = r.daemon->input().command;
  t.theta = r.daemon->input().gait;
  t.gait = cs.g;
  t.gait_frequency = cs.frequency;
  t.clock = r.clock;
  std::string why;
  if (r.world->FillTick(&t, dt, &why)) {
    if (r.report.falls++ == 0) r.report.fall_reason = why;
    if (r.live) ++r.live->falls;
    log::Get("farm")->info("{} fell at t={:.2f}s: {}", r.report.name, t.time, why);
  }
  if (r.report.log.empty()) r.start_pos = t.base_pos;
  if (r.live) r.live->sim_time_s = t.time;
  r.report.log.push_back(t);
  r.clock += dt * cs.frequency;
  r.clock -= std::floor(r.clock);
}

// Moves to the command segment for simulated time `t` and tells the daemon.
void UpdateCommand(FarmRobot& r, double t) {
  size_t s = r.segment;
  while (s + 1 < r.commands.size() && r.commands[s + 1].start_s <= t + 1e-6) ++s;  // t sums steps
  if (s != r.segment || !r.command_set) {
    r.segment = s;
    r.command_set = true;
    const Segment& c = r.commands[s];
    r.daemon->SetCommand(c.vx, c.vy, c.wz, c.gait);
  }
}

// Classifies this tick's exchange (and answers to earlier ticks that came late).
void Account(FarmRobot& r, uint64_t answered_before, uint64_t sent_before, double deadline_s,
             bool lockstep) {
  auto& rep = r.report;
  auto& ex = *r.link;
  const auto sc = r.session->counters();
  const uint64_t sent0 = rep.sent, answered0 = rep.answered, late0 = rep.late, lost0 = rep.lost;
  // Every round trip goes to the robot's histogram and to the live one.
  auto record = [&](double rtt_s) {
    const auto us = static_cast<uint64_t>(std::max(0.0, rtt_s) * 1e6);
    rep.rtt.Record(us);
    if (r.live) r.live->Record(us);
  };
  auto record_missing = [&] {
    rep.rtt.RecordMissing();
    if (r.live) r.live->RecordMissing();
  };
  ++rep.ticks;
  if (!r.daemon->asked()) {
    ++rep.not_asked;
  } else if (!ex.sent_this_tick_ || sc.sent == sent_before) {
    // No session (nothing to send to), or the socket refused the datagram.
    ++rep.no_session;
    if (ex.sent_this_tick_) ex.pending_.erase(ex.last_key_);
  } else {
    ++rep.sent;
    auto it = ex.pending_.find(ex.last_key_);
    if (it == ex.pending_.end()) {
      // Cannot happen (SendTo made it and only Account erases); count it lost if it does.
      ++rep.lost;
      record_missing();
    } else {
      auto& e = it->second;
      // Real time: in time is what the daemon's session accepted before its deadline (the
      // clock read after the receive may be a little later on a loaded machine). Lockstep:
      // the session waited up to lockstep_wait_s, so the deadline is judged here.
      const bool used = sc.answered > answered_before;
      const double rtt = e.answer_s - e.intended_s;
      if (used && (!lockstep || rtt <= deadline_s + 1e-9)) {
        ++rep.answered;
        record(rtt);
        ex.pending_.erase(it);
      } else if (e.answered) {  // after the deadline (or lockstep: slower than it), or refused
        ++rep.late;
        const bool refused = e.status != proto::ACTION_OK && e.status != proto::ACTION_DEGRADED;
        if (refused) {
          ++rep.refused;
          record_missing();
        } else {
          record(rtt);
        }
        ex.pending_.erase(it);
      } else {
        e.resolved_lost_pending = true;  // lost unless an answer still comes
      }
    }
  }
  // Answers to earlier ticks: late after all.
  for (const auto& k : ex.late_answers_) {
    auto it = ex.pending_.find(k);
    if (it == ex.pending_.end()) continue;
    ++rep.late;
    record(it->second.answer_s - it->second.intended_s);
    ex.pending_.erase(it);
  }
  ex.late_answers_.clear();
  // Forget entries long resolved as lost-pending: 2 s of ticks is far beyond any answer.
  if (ex.pending_.size() > 256) {
    for (auto i = ex.pending_.begin(); i != ex.pending_.end();) {
      if (i->second.resolved_lost_pending && i->second.intended_s < MonotonicSeconds() - 2.0 &&
          !i->second.answered) {
        ++rep.lost;
        record_missing();
        i = ex.pending_.erase(i);
      } else {
        ++i;
      }
    }
  }
  if (r.live) {
    ++r.live->ticks;
    r.live->sent += rep.sent - sent0;
    r.live->answered += rep.answered - answered0;
    r.live->late += rep.late - late0;
    r.live->lost += rep.lost - lost0;
  }
}

void DaemonTick(FarmRobot& r, double wait_until, double safety_now, double intended,
                double deadline_s, bool lockstep) {
  const auto sc = r.session->counters();
  r.link->BeginTick(intended);
  const std::string server_at_start = r.record_timeline ? r.session->server_address() : "";
  r.daemon->Tick(wait_until, safety_now);
  if (r.record_timeline) {
    FarmTick t;
    t.server_at_start = server_at_start;
    t.intended_s = intended;
    t.answered = r.session->counters().answered > sc.answered;
    if (t.answered) {
      const auto it = r.link->pending_.find(r.link->last_key_);
      t.answer_s = it != r.link->pending_.end() && it->second.answered ? it->second.answer_s
                                                                   : MonotonicSeconds();
    }
    t.server = r.session->server_address();
    r.report.timeline.push_back(std::move(t));
  }
  Account(r, sc.answered, sc.sent, deadline_s, lockstep);
  // A resume: blending back to the policy after a crouch (not the blend-in after standing up).
  const auto state = r.daemon->safety().state();
  if (r.live && state == clients::SafetyState::kHold && r.last_state != clients::SafetyState::kHold)
    ++r.live->holds;
  if (state == clients::SafetyState::kBlendBack &&
      (r.last_state == clients::SafetyState::kRampToSafe || r.last_state == clients::SafetyState::kSafe))
    ++r.report.resumes;
  r.last_state = state;
}

void RunLockstep(FarmRobot& r, const proto::FarmConfig& c, double t0, const std::atomic<bool>& stop) {
  const double period = ControlPeriod(c);
  const int inner = static_cast<int>(std::lround(period / c.world_step_s()));
  const long ticks = std::lround(c.duration_s() / period);
  const double deadline = r.daemon_config.session().answer_deadline_s();
  for (long k = 0; k < ticks && !stop; ++k) {
    if (c.lockstep_max_speed() > 0) SleepUntil(t0 + k * period / c.lockstep_max_speed());
    const double t_sim = r.world->sim_time();
    const double now = MonotonicSeconds();
    UpdateCommand(r, t_sim);
    LogTick(r, period);
    // An observation the faults will lose is not waited for: nobody answers it.
    const double wait_until = r.link->WillDropNextSend() ? now : now + c.lockstep_wait_s();
    DaemonTick(r, wait_until, t_sim, now, deadline, true);
    for (int i = 0; i < inner; ++i) r.world->Step();
  }
}

void RunRealtimeWorld(FarmRobot& r, const proto::FarmConfig& c, double t0, const std::atomic<bool>& stop) {
  const double dt = c.world_step_s();
  const long steps = std::lround(c.duration_s() / dt);
  for (long k = 1; k <= steps && !stop; ++k) {
    const double due = t0 + k * dt;  // the step that ends at sim time k*dt
    SleepUntil(due - dt);
    r.world->Step();
    const double lag = MonotonicSeconds() - due;
    r.world_lag.Record(static_cast<uint64_t>(std::max(0.0, lag) * 1e6));
  }
}

void RunRealtimeDaemon(FarmRobot& r, const proto::FarmConfig& c, double t0, const std::atomic<bool>& stop) {
  const double period = ControlPeriod(c);
  const double deadline = std::min(r.daemon_config.session().answer_deadline_s(), 0.9 * period);
  const long ticks = std::lround((c.duration_s() - r.phase_s) / period);
  for (long k = 0; k < ticks && !stop; ++k) {
    const double tick = t0 + r.phase_s + k * period;
    SleepUntil(tick);
    const double start = MonotonicSeconds();
    r.tick_lag.Record(static_cast<uint64_t>(std::max(0.0, start - tick) * 1e6));
    UpdateCommand(r, r.world->sim_time());
    LogTick(r, period);
    // A tick that starts late still has its deadline from the intended time (it is late).
    DaemonTick(r, std::max(tick + deadline, start), -1, tick, deadline, false);
  }
}

// The robots of every group, each with its world, daemon, session and fault injection.
std::vector<std::unique_ptr<FarmRobot>> MakeRobots(const proto::FarmConfig& c, const FarmPki* pki,
                                                   const std::string& host, uint32_t port,
                                                   bool lockstep, double period) {
  std::vector<std::unique_ptr<FarmRobot>> robots;
  std::mt19937_64 phase_rng(c.seed() * 7919 + 3);
  std::map<std::string, int> per_kind;
  for (const auto& g : c.group()) {
    const proto::RobotDescription desc = LoadFarmRobot(g.robot());
    const auto segments = Segments(g.command_size() ? g.command() : c.command(), "command");
    for (int i = 0; i < g.count(); ++i) {
      auto r = std::make_unique<FarmRobot>();
      const int index = static_cast<int>(robots.size());
      r->report.robot = g.robot();
      r->report.name = g.robot() + "#" + std::to_string(per_kind[g.robot()]++);
      r->desc = desc;
      r->commands = segments;
      r->world = std::make_unique<FarmWorld>(desc, g.slope_deg(), g.randomize(),
                                             c.seed() * 1000003ull + index, c.world_step_s(),
                                             r->report.name);
      proto::RobotDaemonConfig dc = c.daemon();
      dc.set_robot(g.robot() == "go1" ? "go1" : "stoch5");
      dc.set_status_every_s(0);
      dc.set_duration_s(0);
      if (dc.session().server_size() == 0 || c.serve()) {
        dc.mutable_session()->clear_server();
        auto* e = dc.mutable_session()->add_server();
        e->set_host(host);
        e->set_tcp_port(port);
      }
      if (pki) *dc.mutable_session()->mutable_tls() = pki->robots.at(index);
      // Each robot its own id, so that a fleet name's replicas are shared out among them.
      if (dc.session().robot_id().empty()) dc.mutable_session()->set_robot_id(r->report.name);
      r->daemon_config = dc;
      r->session = std::make_unique<clients::ClientSession>(dc.session(), desc);
      r->link = std::make_unique<FaultyLink>(&r->session->socket(), c.faults(), lockstep,
                                             c.seed() * 104729ull + index);
      r->session->SetTransport(r->link.get());
      r->daemon = std::make_unique<clients::RobotDaemon>(dc, desc, r->world.get(), r->session.get());
      r->phase_s = lockstep ? 0 : std::uniform_real_distribution<double>(0, period)(phase_rng);
      robots.push_back(std::move(r));
    }
  }
  return robots;
}

// Sessions first: every robot opens its session before the clock starts.
void OpenSessions(const std::vector<std::unique_ptr<FarmRobot>>& robots) {
  auto logger = log::Get("farm");
  for (auto& r : robots)
    if (!r->daemon->Begin(2.0)) throw std::runtime_error(r->report.name + ": no state from its world");
  const double open_until = MonotonicSeconds() + 3.0;
  for (auto& r : robots)
    while (!r->session->connected() && MonotonicSeconds() < open_until)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
  for (auto& r : robots)
    if (!r->session->connected())
      logger->warn("{}: no session yet after 3 s; starting anyway", r->report.name);
}

// Runs the robots' threads on the configured clock, and the server restart when asked for;
// sets the report's wall time and restart figures. Returns the restart's error ("" if none).
std::string RunClocks(const std::vector<std::unique_ptr<FarmRobot>>& robots,
                      const proto::FarmConfig& c, bool lockstep, InProcessServer* srv,
                      const FarmHooks& hooks, FarmReport* report) {
  auto logger = log::Get("farm");
  std::atomic<bool> stop{false};
  const double t0 = MonotonicSeconds() + 0.05;
  std::vector<std::thread> threads;
  for (auto& r : robots) {
    FarmRobot* p = r.get();
    if (lockstep) {
      threads.emplace_back([p, &c, t0, &stop] { RunLockstep(*p, c, t0, stop); });
    } else {
      threads.emplace_back([p, &c, t0, &stop] { RunRealtimeWorld(*p, c, t0, stop); });
      threads.emplace_back([p, &c, t0, &stop] { RunRealtimeDaemon(*p, c, t0, stop); });
    }
  }
  std::atomic<bool> done{false};
  std::thread during;
  if (hooks.during_run) {
    FarmRunning live;
    live.t0 = t0;
    live.done = &done;
    live.servers = [&robots] {
      std::vector<std::string> out;
      for (const auto& r : robots) out.push_back(r->session->server_address());
      return out;
    };
    during = std::thread([&hooks, live] { hooks.during_run(live); });
  }
  // The restart, on wall time into the run.
  std::string restart_error;
  if (srv && c.faults().restart_at_s() >= 0 && c.faults().restart_at_s() < c.duration_s()) {
    SleepUntil(t0 + c.faults().restart_at_s());
    const double down_at = MonotonicSeconds();
    logger->info("farm: stopping the server at t={:.2f}s (restart in {:.2f} s)", down_at - t0,
                 c.faults().restart_down_s());
    srv->Stop();
    SleepUntil(down_at + c.faults().restart_down_s());
    try {
      srv->Restart();
      ++report->server_restarts;
      report->restart_at_s = down_at - t0;
      report->restart_down_s = MonotonicSeconds() - down_at;
      logger->info("farm: server back at t={:.2f}s", MonotonicSeconds() - t0);
    } catch (const std::exception& e) {
      restart_error = e.what();
      logger->error("farm: {}", restart_error);
    }
  }
  for (auto& t : threads) t.join();
  report->wall_s = MonotonicSeconds() - t0;
  done = true;
  if (during.joinable()) during.join();
  return restart_error;
}

// One robot's report at the end of the run: exchanges still open count as late or lost, the
// session's and the watchdog's counters, the walking metrics and the real-time health.
void FinishRobot(FarmRobot* r, const proto::FarmConfig& c, bool lockstep) {
  FarmRobotReport& rep = r->report;
  for (auto& kv : r->link->pending_) {
    if (kv.second.answered) {  // came after its tick was over: late
      ++rep.late;
      rep.rtt.Record(static_cast<uint64_t>(std::max(0.0, kv.second.answer_s - kv.second.intended_s) * 1e6));
    } else {
      ++rep.lost;
      rep.rtt.RecordMissing();
    }
  }
  r->link->pending_.clear();
  rep.fault_dropped_out = r->link->dropped_out_;
  rep.fault_dropped_back = r->link->dropped_back_;
  const auto sc = r->session->counters();
  rep.session_answered = sc.answered;
  rep.session_sent = sc.sent;
  rep.sessions = sc.sessions;
  const auto& s = r->daemon->safety().counters();
  rep.holds = s.entered[static_cast<int>(clients::SafetyState::kHold)];
  rep.crouches = s.entered[static_cast<int>(clients::SafetyState::kRampToSafe)];
  rep.tilt_stops = s.entered[static_cast<int>(clients::SafetyState::kStopped)];
  rep.rejected_actions = s.rejected_actions;
  rep.clamped_joints = s.clamped_joints;
  rep.rate_limited_joints = s.rate_limited_joints;
  rep.active_ticks = s.ticks_in[static_cast<int>(clients::SafetyState::kActive)];
  rep.held_ticks = s.ticks_in[static_cast<int>(clients::SafetyState::kHold)];
  eval::MetricsOptions mo;
  mo.steady_after_s = c.steady_after_s();
  rep.metrics = eval::ComputeMetrics(rep.log, mo);
  if (!rep.log.empty()) {
    const Eigen::Vector3d d = rep.log.back().base_pos - r->start_pos;
    rep.distance_m = std::hypot(d.x(), d.y());
  }
  rep.sim_time_s = r->world->sim_time();
  if (!lockstep) {
    rep.world_lag_p99_ms = r->world_lag.QuantileMs(0.99);
    rep.world_lag_max_ms = r->world_lag.max_us() / 1000.0;
    rep.tick_lag_p99_ms = r->tick_lag.QuantileMs(0.99);
  }
}

// Adds one robot's counts into the farm's sums.
void AddToFarm(const FarmRobotReport& rep, FarmReport* report) {
  report->rtt.Merge(rep.rtt);
  report->ticks += rep.ticks;
  report->sent += rep.sent;
  report->answered += rep.answered;
  report->late += rep.late;
  report->lost += rep.lost;
  report->no_session += rep.no_session;
  report->holds += rep.holds;
  report->crouches += rep.crouches;
  report->resumes += rep.resumes;
  report->tilt_stops += rep.tilt_stops;
  report->falls += rep.falls;
}

}  // namespace

FarmReport RunFarm(const proto::FarmConfig& in, FarmLive* live, const FarmHooks& hooks) {
  ValidateFarmConfig(in);
  const proto::FarmConfig c = Normalised(in);
  auto logger = log::Get("farm");
  const bool lockstep = c.clock() == "lockstep";
  FarmReport report;
  report.clock = c.clock();
  report.duration_s = c.duration_s();
  report.faults = c.faults();
  const double period = ControlPeriod(c);
  report.deadline_ms = 1e3 * (lockstep ? c.daemon().session().answer_deadline_s()
                                       : std::min(c.daemon().session().answer_deadline_s(), 0.9 * period));
  // The certificates (--tls), the server, the robots and their sessions; then the run.
  std::unique_ptr<FarmPki> pki;
  if (c.tls()) {
    if (!c.serve()) throw ConfigError("tls: the farm makes its certificates only for its own server (serve)");
    pki = std::make_unique<FarmPki>(c);
    logger->info("farm: TLS 1.3 with a CA and {} robot certificates made for this run", pki->robots.size());
  }
  std::string host;
  uint32_t port = 0;
  const std::unique_ptr<InProcessServer> srv = StartServer(c, pki.get(), &report, &host, &port);
  const auto robots = MakeRobots(c, pki.get(), host, port, lockstep, period);
  for (auto& r : robots) {
    r->live = live;
    r->record_timeline = hooks.record_timeline;
  }
  logger->info("farm: {} robots, {} clock, {:.1f} s, server {}", robots.size(), c.clock(),
               c.duration_s(), report.server);
  OpenSessions(robots);
  const std::string restart_error = RunClocks(robots, c, lockstep, srv.get(), hooks, &report);
  // Answers still in flight get a moment to arrive, then the sessions close.
  for (auto& r : robots) r->daemon->End();
  for (auto& r : robots) {
    FinishRobot(r.get(), c, lockstep);
    AddToFarm(r->report, &report);
    report.robots.push_back(std::move(r->report));
  }
  if (!lockstep) {
    bool kept = true;
    for (const auto& r : report.robots)
      kept = kept && r.world_lag_p99_ms < 1e3 * period && r.sim_time_s >= 0.98 * std::min(report.wall_s, c.duration_s());
    report.kept_real_time = kept && report.miss_fraction() < 0.01;
  }
  if (!restart_error.empty()) throw std::runtime_error(restart_error);
  return report;
}

}  // namespace morphd::farm
