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
#include <filesystem>
#include <sstream>
#include <thread>

#include "clients/backend.h"
#include "clients/robot_daemon.h"
#include "clients/session.h"
#include "clients/udp_socket.h"
#include "proto/cli.h"
#include "proto/gait.h"
#include "proto/logging.h"
#include "proto/robot.h"
#include "proto/textproto.h"
#include "proto/tls.h"
#include "server/cli.h"
#include "server/scheduler.h"
#include "server/server.h"
#include "sim/farm/farm_link.h"
#include "sim/farm/farm_world.h"

namespace morphd::farm {
namespace {

using clients::MonotonicSeconds;

void SleepUntil(double t) {
  const double left = t - MonotonicSeconds();
  if (left > 0) std::this_thread::sleep_for(std::chrono::duration<double>(left));
}

struct Segment {
  double start_s;
  double vx, vy, wz;
  std::string gait;
  Gait g;
  double frequency;
};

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
};

proto::FarmConfig Normalised(const proto::FarmConfig& in) {
  proto::FarmConfig c = in;
  if (c.group_size() == 0) {
    for (const auto& item : cli::SplitList(c.robots())) {
      const auto eq = item.find('=');
      auto* g = c.add_group();
      g->set_robot(item.substr(0, eq));
      if (eq != std::string::npos) {
        try {
          size_t used = 0;
          const int n = std::stoi(item.substr(eq + 1), &used);
          if (used != item.size() - eq - 1) throw std::invalid_argument("trailing");
          g->set_count(n);
        } catch (const std::exception&) {
          throw ConfigError("robots: '" + item + "' is not name=count");
        }
      }
    }
  }
  if (c.command_size() == 0) c.add_command();
  return c;
}

std::vector<Segment> Segments(const google::protobuf::RepeatedPtrField<proto::FarmCommand>& cs,
                              const std::string& where) {
  std::vector<Segment> out;
  double last = -1;
  for (const auto& c : cs) {
    const auto g = GaitFromName(c.gait());
    if (!g) throw ConfigError(where + ".gait must be trot, pronk, bound or pace, got '" + c.gait() + "'");
    if (!(c.start_s() >= 0) || c.start_s() < last)
      throw ConfigError(where + ".start_s must be >= 0 and ascending");
    if (!std::isfinite(c.vx()) || !std::isfinite(c.vy()) || !std::isfinite(c.wz()))
      throw ConfigError(where + ": vx, vy and wz must be finite");
    if (!(c.gait_frequency_hz() > 0)) throw ConfigError(where + ".gait_frequency_hz must be > 0");
    last = c.start_s();
    out.push_back({c.start_s(), c.vx(), c.vy(), c.wz(), c.gait(), *g, c.gait_frequency_hz()});
  }
  if (out.empty() || out.front().start_s > 0) {
    Segment s{0, 0, 0, 0, "trot", Gait::kTrot, 3.0};
    out.insert(out.begin(), s);
  }
  return out;
}

double ControlPeriod(const proto::FarmConfig& c) { return 1.0 / c.daemon().control_hz(); }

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
    log::Get("farm")->info("{} fell at t={:.2f}s: {}", r.report.name, t.time, why);
  }
  if (r.report.log.empty()) r.start_pos = t.base_pos;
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
      rep.rtt.RecordMissing();
    } else {
      auto& e = it->second;
      // Real time: in time is what the daemon's session accepted before its deadline (the
      // clock read after the receive may be a little later on a loaded machine). Lockstep:
      // the session waited up to lockstep_wait_s, so the deadline is judged here.
      const bool used = sc.answered > answered_before;
      const double rtt = e.answer_s - e.intended_s;
      if (used && (!lockstep || rtt <= deadline_s + 1e-9)) {
        ++rep.answered;
        rep.rtt.Record(static_cast<uint64_t>(std::max(0.0, rtt) * 1e6));
        ex.pending_.erase(it);
      } else if (e.answered) {  // after the deadline (or lockstep: slower than it), or refused
        ++rep.late;
        const bool refused = e.status != proto::ACTION_OK && e.status != proto::ACTION_DEGRADED;
        if (refused) {
          ++rep.refused;
          rep.rtt.RecordMissing();
        } else {
          rep.rtt.Record(static_cast<uint64_t>(std::max(0.0, rtt) * 1e6));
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
    rep.rtt.Record(static_cast<uint64_t>(std::max(0.0, it->second.answer_s - it->second.intended_s) * 1e6));
    ex.pending_.erase(it);
  }
  ex.late_answers_.clear();
  // Forget entries long resolved as lost-pending: 2 s of ticks is far beyond any answer.
  if (ex.pending_.size() > 256) {
    for (auto i = ex.pending_.begin(); i != ex.pending_.end();) {
      if (i->second.resolved_lost_pending && i->second.intended_s < MonotonicSeconds() - 2.0 &&
          !i->second.answered) {
        ++rep.lost;
        rep.rtt.RecordMissing();
        i = ex.pending_.erase(i);
      } else {
        ++i;
      }
    }
  }
}

void DaemonTick(FarmRobot& r, double wait_until, double safety_now, double intended,
                double deadline_s, bool lockstep) {
  const auto sc = r.session->counters();
  r.link->BeginTick(intended);
  r.daemon->Tick(wait_until, safety_now);
  Account(r, sc.answered, sc.sent, deadline_s, lockstep);
  // A resume: blending back to the policy after a crouch (not the blend-in after standing up).
  const auto state = r.daemon->safety().state();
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

// The in-process server and its restart.
class InProcessServer {
 public:
  InProcessServer(const proto::ServeConfig& config) : config_(config) {
    std::string path;
    policy_ = server::LoadServePolicy(config_, &path);
    trained_ = !path.empty();
    const auto o = server::ResolveSampleOptions(config_.scheduler(), *policy_);
    sampler_ = models::SamplerName(o.kind) + std::to_string(o.steps);
    server_ = std::make_unique<server::Server>(config_, policy_);
    server_->Start();
    // Restarts come back on the same ports, so robots reconnect to the address they know.
    config_.set_tcp_port(server_->tcp_port());
    config_.set_udp_port(server_->udp_port());
  }
  ~InProcessServer() { Stop(); }
  void Stop() {
    std::lock_guard<std::mutex> lock(mu_);
    if (server_) server_->Shutdown();
    server_.reset();
  }
  // Starts it again; retries the bind for up to 2 s (the old sockets may linger).
  void Restart() {
    std::string last;
    for (int i = 0; i < 40; ++i) {
      try {
        auto s = std::make_unique<server::Server>(config_, policy_);
        s->Start();
        std::lock_guard<std::mutex> lock(mu_);
        server_ = std::move(s);
        return;
      } catch (const std::exception& e) {
        last = e.what();
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    }
    throw std::runtime_error("the in-process server did not come back: " + last);
  }
  uint16_t tcp_port() const { return static_cast<uint16_t>(config_.tcp_port()); }
  std::string identity() const { return policy_->identity(); }
  bool trained() const { return trained_; }
  const std::string& sampler() const { return sampler_; }

 private:
  proto::ServeConfig config_;
  std::shared_ptr<const models::Policy> policy_;
  std::unique_ptr<server::Server> server_;
  std::mutex mu_;
  bool trained_ = false;
  std::string sampler_;
};


}  // namespace

void ValidateFarmConfig(const proto::FarmConfig& in) {
  const proto::FarmConfig c = Normalised(in);
  if (c.clock() != "realtime" && c.clock() != "lockstep")
    throw ConfigError("clock must be realtime or lockstep, got '" + c.clock() + "'");
  if (!(c.duration_s() > 0 && c.duration_s() <= 24 * 3600)) throw ConfigError("duration_s must be in (0, 86400]");
  const double hz = c.daemon().control_hz();
  if (!(hz > 0 && hz <= 1000)) throw ConfigError("daemon.control_hz must be in (0, 1000]");
  const double period = 1.0 / hz;
  const double ws = c.world_step_s();
  const double n = ws / 0.0005, m = period / ws;
  if (!(ws >= 0.0005 && ws <= period) || std::abs(n - std::round(n)) > 1e-6 ||
      std::abs(m - std::round(m)) > 1e-6)
    throw ConfigError("world_step_s must be a multiple of 0.0005 s that divides the control period");
  if (!(c.lockstep_wait_s() > 0)) throw ConfigError("lockstep_wait_s must be > 0");
  if (!(c.lockstep_max_speed() >= 0)) throw ConfigError("lockstep_max_speed must be >= 0");
  if (!(c.daemon().session().answer_deadline_s() > 0))
    throw ConfigError("daemon.session.answer_deadline_s must be > 0");
  const auto& f = c.faults();
  if (!(f.loss() >= 0 && f.loss() < 1)) throw ConfigError("faults.loss must be in [0, 1)");
  if (!(f.delay_ms() >= 0) || !(f.jitter_ms() >= 0))
    throw ConfigError("faults.delay_ms and faults.jitter_ms must be >= 0");
  if (f.restart_at_s() >= 0 && !c.serve())
    throw ConfigError("faults.restart_at_s needs serve = true (the farm restarts its own server)");
  if (!(f.restart_down_s() >= 0)) throw ConfigError("faults.restart_down_s must be >= 0");
  if (!c.serve() && (c.tcp_port() == 0 || c.tcp_port() > 65535) &&
      c.daemon().session().server_size() == 0)
    throw ConfigError("tcp_port must be in [1, 65535]");
  int total = 0;
  for (int i = 0; i < c.group_size(); ++i) {
    const auto& g = c.group(i);
    const std::string where = "group[" + std::to_string(i) + "]";
    bool known = false;
    for (const auto& name : FarmRobotNames()) known = known || name == g.robot();
    if (!known) throw ConfigError(where + ".robot must be go1, stoch4 or stoch5, got '" + g.robot() + "'");
    if (g.count() < 0) throw ConfigError(where + ".count must be >= 0");
    if (!(std::abs(g.slope_deg()) < 45)) throw ConfigError(where + ".slope_deg must be in (-45, 45)");
    Segments(g.command_size() ? g.command() : c.command(), where + ".command");
    total += g.count();
  }
  if (total < 1 || total > 512) throw ConfigError("the farm needs 1 to 512 robots, got " + std::to_string(total));
}

// --tls: a CA, the server's and every robot's certificate and the allow list, made for this run
// in a temporary directory (removed by the destructor).
struct FarmPki {
  std::string dir;
  proto::TlsConfig server;
  std::vector<proto::TlsConfig> robots;  // in the order the robots are made
  std::string allow_list;

  explicit FarmPki(const proto::FarmConfig& c) {
    std::string tmpl = (std::filesystem::temp_directory_path() / "morphd-farm-pki-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) throw std::runtime_error("farm --tls: cannot make a temporary directory");
    dir = tmpl;
    const auto ca = tls::MakeCa("morphd farm CA", 1);
    const auto write = [&](const std::string& name, const std::string& s, bool secret) {
      tls::WriteFile(dir + "/" + name, s, secret);
      return dir + "/" + name;
    };
    const std::string ca_file = write("ca.pem", ca.cert_pem, false);
    auto config = [&](const std::string& name, const tls::KeyPair& k) {
      proto::TlsConfig t;
      t.set_ca_file(ca_file);
      t.set_cert_file(write(name + ".pem", k.cert_pem, false));
      t.set_key_file(write(name + ".key", k.key_pem, true));
      return t;
    };
    server = config("server", tls::Issue(ca, {"farm-server", tls::Role::kServer, {"127.0.0.1"}, 1}));
    proto::AllowList allow;
    std::map<std::string, int> per_kind;
    for (const auto& g : c.group()) {
      const proto::RobotDescription desc = LoadFarmRobot(g.robot());
      for (int i = 0; i < g.count(); ++i) {
        const std::string id = "farm-" + g.robot() + "-" + std::to_string(per_kind[g.robot()]++);
        robots.push_back(config(id, tls::Issue(ca, {id, tls::Role::kRobot, {}, 1})));
        auto* r = allow.add_robot();
        r->set_identity(id);
        r->set_robot(desc.name());
        *r->mutable_profile() = desc.profile();
      }
    }
    allow_list = write("allow.txtpb", ToTextProto(allow), false);
  }
  ~FarmPki() {
    std::error_code ec;
    std::filesystem::remove_all(dir, ec);
  }
};

namespace {

// The in-process server (serve = true, with the run's certificates under --tls) or the external
// address the robots use; fills the report's server, model and sampler.
std::unique_ptr<InProcessServer> StartServer(const proto::FarmConfig& c, const FarmPki* pki,
                                             FarmReport* report, std::string* host_out,
                                             uint32_t* port_out) {
  std::unique_ptr<InProcessServer> srv;
  std::string host = c.host();
  uint32_t port = c.tcp_port();
  if (c.serve()) {
    proto::ServeConfig sc = c.server();
    if (!sc.has_bind_address()) sc.set_bind_address("127.0.0.1");
    if (!sc.has_tcp_port()) sc.set_tcp_port(0);
    if (!sc.has_udp_port()) sc.set_udp_port(0);
    if (!sc.has_metrics_port()) sc.set_metrics_port(-1);
    if (!sc.has_max_sessions()) sc.set_max_sessions(1024);
    sc.set_credential(c.daemon().session().credential());
    if (pki) {
      *sc.mutable_tls() = pki->server;
      sc.set_allow_list(pki->allow_list);
    }
    srv = std::make_unique<InProcessServer>(sc);
    host = "127.0.0.1";
    port = srv->tcp_port();
    report->server = "in-process 127.0.0.1:" + std::to_string(port);
    report->model = srv->identity();
    report->trained_model = srv->trained();
    report->sampler = srv->sampler();
    if (!srv->trained())
      log::Get("farm")->info(
          "the in-process server runs an UNTRAINED random policy (no model file found): "
          "latency and counters are real, walking metrics are not a policy's");
  } else {
    report->server = c.daemon().session().server_size()
                        ? c.daemon().session().server(0).host() + ":" +
                              std::to_string(c.daemon().session().server(0).tcp_port())
                        : host + ":" + std::to_string(port);
  }
  *host_out = host;
  *port_out = port;
  return srv;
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
                      FarmReport* report) {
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

FarmReport RunFarm(const proto::FarmConfig& in) {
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
  logger->info("farm: {} robots, {} clock, {:.1f} s, server {}", robots.size(), c.clock(),
               c.duration_s(), report.server);
  OpenSessions(robots);
  const std::string restart_error = RunClocks(robots, c, lockstep, srv.get(), &report);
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
