#include "app/drill.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <random>
#include <mutex>
#include <sstream>
#include <thread>

#include "clients/udp_socket.h"
#include "proto/cli.pb.h"
#include "proto/json.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "sim/farm/farm.h"

extern char** environ;

namespace morphd::app {
namespace {

namespace fs = std::filesystem;
using clients::MonotonicSeconds;

void SleepUntil(double t, const std::atomic<bool>* stop = nullptr) {
  while (MonotonicSeconds() < t && !(stop && stop->load()))
    std::this_thread::sleep_for(std::chrono::duration<double>(std::min(0.01, t - MonotonicSeconds())));
}

// The HTTP status of GET `path` on ip:port (0 when nothing answered within `timeout_s`).
int HttpStatus(const std::string& ip, int port, const std::string& path, double timeout_s) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd < 0) return 0;
  timeval tv{static_cast<time_t>(timeout_s), static_cast<suseconds_t>(std::fmod(timeout_s, 1.0) * 1e6)};
  ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  ::setsockopt(fd, SOL_SOCKET, SO_SNDTIMEO, &tv, sizeof tv);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  ::inet_pton(AF_INET, ip.c_str(), &a.sin_addr);
  int status = 0;
  if (::connect(fd, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0) {
    const std::string req = "GET " + path + " HTTP/1.0\r\n\r\n";
    if (::send(fd, req.data(), req.size(), MSG_NOSIGNAL) == static_cast<ssize_t>(req.size())) {
      char buf[256];
      const ssize_t n = ::recv(fd, buf, sizeof buf - 1, 0);
      if (n > 12) {
        buf[n] = 0;
        if (std::strncmp(buf, "HTTP/1.", 7) == 0) status = std::atoi(buf + 9);
      }
    }
  }
  ::close(fd);
  return status;
}

std::string Tail(const std::string& file, size_t bytes) {
  std::ifstream f(file);
  std::stringstream ss;
  ss << f.rdbuf();
  const std::string s = ss.str();
  return s.size() > bytes ? s.substr(s.size() - bytes) : s;
}

// One replica: a `morphd-server` process on its own loopback address.
struct Replica {
  int index = 0;
  std::string ip;
  std::string address;  // "ip:tcp_port", as the daemons' sessions name it
  std::string log;
  pid_t pid = -1;
};

class Fleet {
 public:
  Fleet(const proto::DrillConfig& c, std::string binary, std::string dir) : c_(c), binary_(std::move(binary)), dir_(std::move(dir)) {
    in_addr first{};
    ::inet_pton(AF_INET, c.first_address().c_str(), &first);
    for (int i = 0; i < c.replicas(); ++i) {
      Replica r;
      r.index = i;
      in_addr a{};
      a.s_addr = htonl(ntohl(first.s_addr) + static_cast<uint32_t>(i));
      char buf[INET_ADDRSTRLEN];
      ::inet_ntop(AF_INET, &a, buf, sizeof buf);
      r.ip = buf;
      r.address = r.ip + ":" + std::to_string(c.tcp_port());
      r.log = dir_ + "/replica-" + std::to_string(i) + ".log";
      replicas_.push_back(r);
    }
  }
  ~Fleet() {
    for (auto& r : replicas_) Stop(r.index, SIGKILL, 5.0, nullptr);
  }
  std::vector<Replica>& replicas() { return replicas_; }

  // Starts replica i; throws std::runtime_error if it cannot be spawned.
  void Start(int i) {
    Replica& r = replicas_.at(i);
    std::vector<std::string> args = {binary_,
                                     "--bind_address=" + r.ip,
                                     "--tcp_port=" + std::to_string(c_.tcp_port()),
                                     "--udp_port=" + std::to_string(c_.tcp_port() + 1),
                                     "--metrics_port=" + std::to_string(c_.tcp_port() + 2),
                                     "--log.level=info"};
    if (c_.fleet_secret()) args.push_back("--fleet_secret_file=" + dir_ + "/fleet-secret");
    if (!c_.farm().daemon().session().credential().empty())
      args.push_back("--credential=" + c_.farm().daemon().session().credential());
    std::istringstream extra(c_.server_args());
    for (std::string a; extra >> a;) args.push_back(a);
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t fa;
    posix_spawn_file_actions_init(&fa);
    posix_spawn_file_actions_addopen(&fa, 1, r.log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    posix_spawn_file_actions_adddup2(&fa, 1, 2);
    posix_spawn_file_actions_addclose(&fa, 0);
    const int rc = posix_spawn(&r.pid, binary_.c_str(), &fa, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&fa);
    if (rc != 0) {
      r.pid = -1;
      throw std::runtime_error("cannot start " + binary_ + ": " + std::strerror(rc));
    }
    log::Get("drill")->info("replica {} started on {} (pid {})", i, r.address, r.pid);
  }
  // Seconds until replica i's /readyz says 200; -1 if it exited or `timeout_s` passed first.
  double WaitReady(int i, double timeout_s) {
    Replica& r = replicas_.at(i);
    const double t0 = MonotonicSeconds();
    while (MonotonicSeconds() - t0 < timeout_s) {
      if (r.pid <= 0 || Exited(r, nullptr)) return -1;
      if (HttpStatus(r.ip, static_cast<int>(c_.tcp_port() + 2), "/readyz", 0.5) == 200)
        return MonotonicSeconds() - t0;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    return -1;
  }
  // Sends `sig` and waits up to `timeout_s` for the exit (then SIGKILL). Returns the seconds
  // until the exit; `*status` its exit status (128 + signal when killed by one).
  double Stop(int i, int sig, double timeout_s, int* status) {
    Replica& r = replicas_.at(i);
    if (r.pid <= 0) return 0;
    const double t0 = MonotonicSeconds();
    ::kill(r.pid, sig);
    int st = 0;
    bool gone = false;
    while (!gone && MonotonicSeconds() - t0 < timeout_s) {
      gone = ::waitpid(r.pid, &st, WNOHANG) == r.pid;
      if (!gone) std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    const double took = MonotonicSeconds() - t0;
    if (!gone) {
      ::kill(r.pid, SIGKILL);
      ::waitpid(r.pid, &st, 0);
    }
    if (status) *status = !gone ? -1 : WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
    r.pid = -1;
    return took;
  }
  bool alive(int i) { return replicas_.at(i).pid > 0 && !Exited(replicas_.at(i), nullptr); }

 private:
  static bool Exited(Replica& r, int* status) {
    int st = 0;
    if (::waitpid(r.pid, &st, WNOHANG) != r.pid) return false;
    if (status) *status = st;
    r.pid = -1;
    return true;
  }
  proto::DrillConfig c_;
  std::string binary_, dir_;
  std::vector<Replica> replicas_;
};

struct Event {
  std::string kind;
  int replica = 0;
  double at = 0;          // monotonic
  double took = -1;       // restart / replace: until ready; drain: until exit
  int exit_status = -1;
  int robots_on = 0;
};

std::string ServerBinary(const proto::DrillConfig& c) {
  if (!c.server_binary().empty()) return c.server_binary();
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  return (exe.parent_path() / "morphd-server").string();
}

void Validate(const proto::DrillConfig& c) {
  if (c.replicas() < 2 || c.replicas() > 16) throw ConfigError("replicas must be in 2..16, got " + std::to_string(c.replicas()));
  in_addr a{};
  if (::inet_pton(AF_INET, c.first_address().c_str(), &a) != 1 || (ntohl(a.s_addr) >> 24) != 127)
    throw ConfigError("first_address must be a 127.x.y.z address, got '" + c.first_address() + "'");
  if ((ntohl(a.s_addr) & 0xff) + static_cast<uint32_t>(c.replicas()) > 255)
    throw ConfigError("first_address + replicas runs past x.y.z.254");
  if (c.tcp_port() < 1 || c.tcp_port() > 65533) throw ConfigError("tcp_port must be in 1..65533");
  if (c.fleet_name().empty() || c.fleet_name().find_first_of(" \t#") != std::string::npos)
    throw ConfigError("fleet_name must be a host name");
  if (!(c.duration_s() > 0 && c.duration_s() <= 3600)) throw ConfigError("duration_s must be in (0, 3600]");
  if (!(c.kill_at_s() > 0 && c.kill_at_s() < c.restart_at_s() && c.restart_at_s() < c.drain_at_s() &&
        c.drain_at_s() < c.duration_s()))
    throw ConfigError("need 0 < kill_at_s < restart_at_s < drain_at_s < duration_s");
  if (!(c.failover_bound_s() > 0)) throw ConfigError("failover_bound_s must be > 0");
  if (!(c.ready_timeout_s() > 0)) throw ConfigError("ready_timeout_s must be > 0");
  const std::string bin = ServerBinary(c);
  if (::access(bin.c_str(), X_OK) != 0) throw ConfigError("server_binary " + bin + " is not an executable file");
}

// The replica index serving the most robots among `servers` (addresses), alive ones only;
// ties go to the lower index. -1 when no robot is on a live replica.
int Busiest(Fleet& fleet, const std::vector<std::string>& servers, int* count) {
  int best = -1, most = 0;
  for (auto& r : fleet.replicas()) {
    if (!fleet.alive(r.index)) continue;
    const int n = static_cast<int>(std::count(servers.begin(), servers.end(), r.address));
    if (n > most) {
      best = r.index;
      most = n;
    }
  }
  *count = most;
  return best;
}

// The events, on the farm's during_run thread.
void RunEvents(const proto::DrillConfig& c, Fleet& fleet, const farm::FarmRunning& live,
               std::vector<Event>* events, std::mutex* mu) {
  auto logger = log::Get("drill");
  auto add = [&](Event e) {
    std::lock_guard<std::mutex> lock(*mu);
    events->push_back(e);
  };
  SleepUntil(live.t0 + c.kill_at_s(), live.done);
  Event kill{"kill"};
  kill.replica = Busiest(fleet, live.servers(), &kill.robots_on);
  if (kill.replica < 0) kill.replica = 0;
  kill.at = MonotonicSeconds();
  logger->info("drill: SIGKILL replica {} ({} robots on it)", kill.replica, kill.robots_on);
  fleet.Stop(kill.replica, SIGKILL, 5.0, &kill.exit_status);
  kill.exit_status = -1;
  add(kill);

  SleepUntil(live.t0 + c.restart_at_s(), live.done);
  Event restart{"restart"};
  restart.replica = kill.replica;
  restart.at = MonotonicSeconds();
  fleet.Start(restart.replica);
  restart.took = fleet.WaitReady(restart.replica, c.ready_timeout_s());
  logger->info("drill: replica {} restarted, ready after {:.2f} s", restart.replica, restart.took);
  add(restart);

  SleepUntil(live.t0 + c.drain_at_s(), live.done);
  Event drain{"drain"};
  drain.replica = Busiest(fleet, live.servers(), &drain.robots_on);
  if (drain.replica < 0) drain.replica = (kill.replica + 1) % c.replicas();
  drain.at = MonotonicSeconds();
  logger->info("drill: SIGTERM replica {} ({} robots on it)", drain.replica, drain.robots_on);
  // The server's own bound is drain_timeout_ms (5 s) plus 1.5 s of goodbyes; 15 s is the pod's
  // grace period before Kubernetes would SIGKILL it.
  int status = -1;
  const double exited = fleet.Stop(drain.replica, SIGTERM, 15.0, &status);
  drain.took = status == -1 ? -1 : exited;
  drain.exit_status = status;
  add(drain);

  Event replace{"replace"};
  replace.replica = drain.replica;
  replace.at = MonotonicSeconds();
  fleet.Start(replace.replica);
  replace.took = fleet.WaitReady(replace.replica, c.ready_timeout_s());
  add(replace);
}

google::protobuf::Value SecondsOrNull(double s) { return s < 0 ? json::Null() : json::NumberOrNull(json::Fixed(s, 4)); }

// What robot `r` saw of a kill or drain of `target` at monotonic `at`.
proto::DrillEventRobot SeeEvent(const farm::FarmRobotReport& r, const std::string& target, double at,
                                double period) {
  proto::DrillEventRobot out;
  out.set_robot(r.name);
  const auto& tl = r.timeline;
  size_t before = tl.size();
  for (size_t i = 0; i < tl.size() && tl[i].intended_s < at; ++i) before = i;
  // The last tick that began before the signal began on the target: the robot was on it.
  out.set_from(before < tl.size() ? tl[before].server_at_start : "");
  out.set_on_target(before < tl.size() && tl[before].server_at_start == target);
  *out.mutable_failover_s() = json::Null();
  if (!out.on_target()) return out;
  // Ticks whose answer was due after the signal, until the first answer from another replica.
  double unanswered = 0;
  for (size_t i = 0; i < tl.size(); ++i) {
    if (tl[i].intended_s + period <= at) continue;
    if (tl[i].answered && tl[i].answer_s > at && tl[i].server != target) {
      out.set_moved(true);
      out.set_to(tl[i].server);
      *out.mutable_failover_s() = json::NumberOrNull(json::Fixed(tl[i].answer_s - at, 4));
      break;
    }
    if (!tl[i].answered) ++unanswered;
  }
  out.set_unanswered_ticks(unanswered);
  return out;
}

}  // namespace

proto::DrillResult RunDrill(const proto::DrillConfig& in) {
  Validate(in);
  proto::DrillConfig c = in;
  auto logger = log::Get("drill");
  std::string tmpl = (fs::temp_directory_path() / "morphd-drill-XXXXXX").string();
  if (!::mkdtemp(tmpl.data())) throw std::runtime_error("drill: cannot make a temporary directory");
  const std::string dir = tmpl;
  struct RemoveDir {
    std::string d;
    ~RemoveDir() {
      std::error_code ec;
      fs::remove_all(d, ec);
    }
  } remove_dir{dir};

  Fleet fleet(c, ServerBinary(c), dir);
  if (c.fleet_secret()) {  // 48 random bytes as hex: the replicas' shared secret for this run
    std::random_device rd;
    std::string hex;
    for (int i = 0; i < 48; ++i) {
      char b[3];
      std::snprintf(b, sizeof b, "%02x", static_cast<unsigned>(rd() & 0xff));
      hex += b;
    }
    std::ofstream(dir + "/fleet-secret") << hex << "\n";
    fs::permissions(dir + "/fleet-secret", fs::perms::owner_read | fs::perms::owner_write);
  }
  // The fleet's name, as a headless Service would answer it: every replica's address.
  const std::string hosts = dir + "/hosts";
  {
    std::ofstream h(hosts);
    for (const auto& r : fleet.replicas()) h << r.ip << " " << c.fleet_name() << "\n";
  }
  for (const auto& r : fleet.replicas()) {
    if (HttpStatus(r.ip, static_cast<int>(c.tcp_port() + 2), "/readyz", 0.2) != 0)
      throw std::runtime_error("drill: something already listens on " + r.ip + ":" +
                               std::to_string(c.tcp_port() + 2) + " (another drill?); pick --tcp_port");
  }
  for (auto& r : fleet.replicas()) fleet.Start(r.index);
  for (auto& r : fleet.replicas()) {
    const double ready = fleet.WaitReady(r.index, c.ready_timeout_s());
    if (ready < 0)
      throw std::runtime_error("drill: replica " + std::to_string(r.index) + " on " + r.address +
                               " did not become ready within " + std::to_string(c.ready_timeout_s()) +
                               " s; its log ends:\n" + Tail(r.log, 2000));
    logger->info("replica {} ready after {:.2f} s", r.index, ready);
  }

  proto::FarmConfig fc = c.farm();
  fc.set_robots(c.robots());
  fc.clear_group();
  fc.set_clock("realtime");
  fc.set_duration_s(c.duration_s());
  fc.set_serve(false);
  fc.set_summary(false);
  fc.set_json("");
  fc.set_plots("");
  auto* session = fc.mutable_daemon()->mutable_session();
  session->clear_server();
  auto* ep = session->add_server();
  ep->set_host(c.fleet_name());
  ep->set_tcp_port(c.tcp_port());
  session->set_hosts_file(hosts);
  if (!fc.has_log()) *fc.mutable_log() = c.log();

  std::vector<Event> events;
  std::mutex mu;
  std::string event_error;
  farm::FarmHooks hooks;
  hooks.record_timeline = true;
  hooks.during_run = [&](const farm::FarmRunning& live) {
    try {
      RunEvents(c, fleet, live, &events, &mu);
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(mu);
      event_error = e.what();
    }
  };
  const farm::FarmReport report = farm::RunFarm(fc, nullptr, hooks);
  double t0 = MonotonicSeconds();
  for (const auto& r : report.robots)
    if (!r.timeline.empty()) t0 = std::min(t0, r.timeline.front().intended_s);

  proto::DrillResult out;
  out.set_replicas(c.replicas());
  out.set_fleet_name(c.fleet_name());
  out.set_duration_s(c.duration_s());
  out.set_failover_bound_s(c.failover_bound_s());
  out.set_fleet_secret(c.fleet_secret());
  auto fail = [&out](const std::string& why) { out.add_failures(why); };
  if (!event_error.empty()) fail("drill events: " + event_error);
  const double period = 1.0 / fc.daemon().control_hz();
  std::map<std::string, double> worst;
  for (const Event& e : events) {
    auto* pe = out.add_events();
    const Replica& target = fleet.replicas().at(e.replica);
    pe->set_kind(e.kind);
    pe->set_replica(e.replica);
    pe->set_address(target.address);
    pe->set_at_s(json::Fixed(e.at - t0, 3));
    pe->set_robots_on_target(e.robots_on);
    *pe->mutable_took_s() = SecondsOrNull(e.took);
    pe->set_exit_status(e.exit_status);
    if (e.kind == "restart" || e.kind == "replace") {
      if (e.took < 0) fail("replica " + std::to_string(e.replica) + " (" + e.kind + ") did not become ready");
      continue;
    }
    if (e.kind == "drain" && e.exit_status != 0)
      fail("the drained replica " + std::to_string(e.replica) +
           (e.exit_status == -1 ? " did not exit within 15 s" : " exited with status " + std::to_string(e.exit_status)));
    int moved = 0;
    for (const auto& r : report.robots) {
      auto seen = SeeEvent(r, target.address, e.at, period);
      if (seen.on_target()) {
        if (!seen.moved()) {
          fail(r.name + " never got an answer from another replica after the " + e.kind);
        } else {
          ++moved;
          const double f = seen.failover_s().number_value();
          worst[r.name] = std::max(worst.count(r.name) ? worst[r.name] : 0.0, f);
          if (f > c.failover_bound_s())
            fail(r.name + ": first answer from another replica " + std::to_string(f) + " s after the " +
                 e.kind + " (bound " + std::to_string(c.failover_bound_s()) + " s)");
        }
      }
      *pe->add_robots() = seen;
    }
    if (moved == 0) fail("the " + e.kind + " of replica " + std::to_string(e.replica) + " moved no robot");
  }
  double lag = 0;
  for (const auto& r : report.robots) {
    auto* pr = out.add_robots();
    pr->set_name(r.name);
    pr->set_ticks(r.ticks);
    pr->set_answered(r.answered);
    pr->set_held_ticks(r.held_ticks);
    pr->set_crouches(r.crouches);
    pr->set_sessions(r.sessions);
    pr->set_failovers(r.sessions > 0 ? r.sessions - 1 : 0);
    pr->set_falls(r.falls);
    pr->set_tilt_stops(r.tilt_stops);
    pr->set_distance_m(json::Fixed(r.distance_m, 3));
    *pr->mutable_worst_failover_s() = worst.count(r.name) ? json::NumberOrNull(worst[r.name]) : json::Null();
    pr->set_final_replica(r.timeline.empty() ? "" : r.timeline.back().server);
    if (r.falls > 0) fail(r.name + " fell " + std::to_string(r.falls) + " times: " + r.fall_reason);
    if (r.tilt_stops > 0) fail(r.name + " tilt-stopped");
    lag = std::max(lag, r.world_lag_p99_ms);
  }
  *out.mutable_farm() = farm::FarmMessage(report).overall();
  out.set_world_lag_p99_ms(json::Fixed(lag, 2));
  {
    std::ifstream f("/proc/loadavg");
    std::string a, b, cc;
    f >> a >> b >> cc;
    out.set_load(a + " " + b + " " + cc);
  }
  out.set_passed(out.failures_size() == 0);
  return out;
}

std::string DrillSummary(const proto::DrillResult& r) {
  std::string s;
  char line[512];
  std::snprintf(line, sizeof line,
                "drill: %d replicas behind '%s' (%s), %zu robots, %.0f s; load %s; world lag p99 %.1f ms\n",
                r.replicas(), r.fleet_name().c_str(),
                r.fleet_secret() ? "fleet secret: any replica answers a session" : "no fleet secret: sessions stay in their replica",
                static_cast<size_t>(r.robots_size()), r.duration_s(), r.load().c_str(), r.world_lag_p99_ms());
  s += line;
  s += "\nevent    replica                at_s  robots_on  took_s  robot       from -> to                          failover_s  unanswered\n";
  for (const auto& e : r.events()) {
    const std::string took = e.took_s().has_number_value() ? std::to_string(e.took_s().number_value()).substr(0, 6) : "-";
    std::snprintf(line, sizeof line, "%-8s %d %-19s %6.2f %10.0f  %-6s\n", e.kind().c_str(), e.replica(),
                  e.address().c_str(), e.at_s(), e.robots_on_target(), took.c_str());
    s += line;
    for (const auto& x : e.robots()) {
      if (!x.on_target()) continue;
      std::snprintf(line, sizeof line, "%57s  %-10s  %-16s -> %-16s  %10s  %10.0f\n", "", x.robot().c_str(),
                    x.from().c_str(), x.to().empty() ? "(none)" : x.to().c_str(),
                    x.failover_s().has_number_value() ? std::to_string(x.failover_s().number_value()).substr(0, 6).c_str() : "-",
                    x.unanswered_ticks());
      s += line;
    }
  }
  s += "\nrobot       ticks  answered  held_ticks  crouches  sessions  falls  worst_failover_s  final replica\n";
  for (const auto& x : r.robots()) {
    std::snprintf(line, sizeof line, "%-10s %6.0f %9.0f %11.0f %9.0f %9.0f %6d  %16s  %s\n", x.name().c_str(), x.ticks(),
                  x.answered(), x.held_ticks(), x.crouches(), x.sessions(), x.falls(),
                  x.worst_failover_s().has_number_value() ? std::to_string(x.worst_failover_s().number_value()).substr(0, 6).c_str() : "-",
                  x.final_replica().c_str());
    s += line;
  }
  s += r.passed() ? "\ndrill PASSED (bound " : "\ndrill FAILED (bound ";
  s += std::to_string(r.failover_bound_s()).substr(0, 5) + " s)\n";
  for (const auto& f : r.failures()) s += "  - " + f + "\n";
  return s;
}

namespace {

int RunDrillVerb(const std::vector<std::string>& argv) {
  proto::DrillConfig config;
  proto::DrillFlags flags;
  const cli::VerbUsage usage{
      "drill",
      "[--config drill.txtpb] [--check] [--replicas 3] [--duration_s 30] [--kill_at_s 8]\n"
      "       [--restart_at_s 14] [--drain_at_s 20] [--failover_bound_s 0.5]\n"
      "       [--server_args '--scheduler.sampler=ddim'] [--json out.json] [--dotted.flags]",
      "  The fleet's failure drill on this machine: --replicas morphd-server processes on\n"
      "  127.0.0.1, .2, ... (same ports), a farm of simulated robots (go1, stoch4, stoch5)\n"
      "  walking in real time through their daemons against --fleet_name (a hosts file maps it\n"
      "  to every replica, as a headless Service does); the busiest replica is SIGKILLed at\n"
      "  --kill_at_s and started again at --restart_at_s, the busiest then is drained with\n"
      "  SIGTERM at --drain_at_s and replaced. Prints per event and robot the failover time\n"
      "  and unanswered ticks, per robot the ticks held and falls; --json writes DrillResult\n"
      "  (proto/results.proto). Exit 0 when no robot fell and every moved robot had an answer\n"
      "  from another replica within --failover_bound_s, 1 otherwise, 2 on bad usage.\n"};
  if (auto rc = cli::ParseVerbArgs(usage, argv, &config, &flags)) return *rc;
  try {
    if (!config.log().has_level()) config.mutable_log()->set_level("warn");
    log::Setup(config.log());
    Validate(config);
  } catch (const ConfigError& e) {
    return cli::UsageError(usage, e.what());
  }
  if (flags.check()) {
    std::printf("%sconfig ok\n", ToTextProto(config).c_str());
    return 0;
  }
  proto::DrillResult result;
  try {
    result = RunDrill(config);
  } catch (const ConfigError& e) {
    std::fprintf(stderr, "morphd drill: %s\n", e.what());
    return 2;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "morphd drill: %s\n", e.what());
    return 1;
  }
  if (config.summary()) std::fputs(DrillSummary(result).c_str(), stdout);
  const std::string j = json::Print(result) + "\n";
  if (config.json() == "-") {
    std::fputs(j.c_str(), stdout);
  } else if (!config.json().empty()) {
    std::ofstream f(config.json());
    f << j;
    if (!f) {
      std::fprintf(stderr, "morphd drill: cannot write %s\n", config.json().c_str());
      return 1;
    }
  }
  return result.passed() ? 0 : 1;
}

}  // namespace

std::vector<cli::Verb> DrillVerbs() {
  return {{"drill", "kill, restart and drain policy server replicas under walking robots (fleet failover)",
           RunDrillVerb}};
}

}  // namespace morphd::app
