#include "clients/session.h"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>
#include <vector>

#include "clients/discovery.h"
#include "proto/logging.h"
#include "proto/textproto.h"
#include "proto/tls.h"

namespace morphd::clients {
namespace {

uint64_t NowUs() {
  return static_cast<uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                   std::chrono::steady_clock::now().time_since_epoch())
                                   .count());
}

// Non-blocking connect with a timeout; returns the fd or -1.
int ConnectTcp(const sockaddr_in& to, double timeout_s, std::string* err) {
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0);
  if (fd < 0) {
    *err = std::strerror(errno);
    return -1;
  }
  const int one = 1;
  ::setsockopt(fd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  if (::connect(fd, reinterpret_cast<const sockaddr*>(&to), sizeof to) != 0 &&
      errno != EINPROGRESS) {
    *err = std::strerror(errno);
    ::close(fd);
    return -1;
  }
  pollfd p{fd, POLLOUT, 0};
  if (::poll(&p, 1, static_cast<int>(timeout_s * 1000)) != 1) {
    *err = "connect timed out";
    ::close(fd);
    return -1;
  }
  int so = 0;
  socklen_t n = sizeof so;
  ::getsockopt(fd, SOL_SOCKET, SO_ERROR, &so, &n);
  if (so != 0) {
    *err = std::strerror(so);
    ::close(fd);
    return -1;
  }
  return fd;
}

bool SendAll(int fd, const std::string& bytes, double timeout_s) {
  size_t off = 0;
  const double end = MonotonicSeconds() + timeout_s;
  while (off < bytes.size()) {
    const ssize_t n = ::send(fd, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
    if (n > 0) {
      off += static_cast<size_t>(n);
      continue;
    }
    if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) return false;
    const double left = end - MonotonicSeconds();
    if (left <= 0) return false;
    pollfd p{fd, POLLOUT, 0};
    ::poll(&p, 1, std::max(1, static_cast<int>(left * 1000)));
  }
  return true;
}

bool IsLoopbackHost(const std::string& host) {
  if (host == "localhost") return true;
  in_addr a{};
  if (::inet_pton(AF_INET, host.c_str(), &a) == 1) return (ntohl(a.s_addr) >> 24) == 127;
  return host == "::1";
}

bool IsLoopbackAddress(const sockaddr_in& a) { return (ntohl(a.sin_addr.s_addr) >> 24) == 127; }

// A name (e.g. a fleet name of a hosts_file) whose every address is on this machine.
bool ResolvesToLoopbackOnly(const std::string& host, const std::string& hosts_file) {
  try {
    const auto all = ResolveAllIpv4(host, 1, hosts_file);
    return std::all_of(all.begin(), all.end(), IsLoopbackAddress);
  } catch (const std::exception&) {
    return false;
  }
}

bool Retryable(proto::RefusalCode c) {
  return c == proto::REFUSAL_SERVER_FULL || c == proto::REFUSAL_SHUTTING_DOWN ||
         c == proto::REFUSAL_TIMEOUT;
}

}  // namespace

// The control connection: plaintext on the socket, or TLS over it.
struct ControlStream {
  int fd = -1;
  std::unique_ptr<tls::ClientChannel> tls;

  bool Send(const proto::ControlMessage& m, double timeout_s) {
    std::string out;
    wire::AppendFrame(m, &out);
    return tls ? tls->Write(out, timeout_s) : SendAll(fd, out, timeout_s);
  }
  // Reads what is available (waiting up to timeout_s); false when the peer closed or failed.
  bool Pump(wire::FrameReader* reader, double timeout_s) {
    char buf[4096];
    if (tls) {
      const long n = tls->Read(buf, sizeof buf, std::max(0.0, timeout_s));
      if (n > 0) reader->Append(std::string_view(buf, static_cast<size_t>(n)));
      return n >= 0;
    }
    pollfd p{fd, POLLIN, 0};
    const int r = ::poll(&p, 1, std::max(0, static_cast<int>(timeout_s * 1000)));
    if (r <= 0) return r == 0 || errno == EINTR;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n == 0) return false;
    if (n < 0) return errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR;
    reader->Append(std::string_view(buf, static_cast<size_t>(n)));
    return true;
  }
  // Why the connection failed, for the log ("" if it simply closed).
  std::string error() const { return tls ? tls->error() : std::string(); }
  // Ends TLS (if any) and closes the socket.
  void Close() {
    if (tls) tls->Shutdown();
    if (fd >= 0) ::close(fd);
    fd = -1;
  }
};

ClientSession::ClientSession(const proto::SessionConfig& config,
                             const proto::RobotDescription& robot)
    : config_(config) {
  if (config.server_size() == 0) throw ConfigError("session.server: at least one server is needed");
  for (const auto& s : config.server())
    if (s.host().empty() || s.tcp_port() == 0 || s.tcp_port() > 65535)
      throw ConfigError("session.server: host must be set and tcp_port in [1, 65535]");
  if (!(config.backoff_initial_s() > 0) || config.backoff_max_s() < config.backoff_initial_s())
    throw ConfigError("session.backoff_initial_s must be > 0 and <= backoff_max_s");
  if (!(config.failover_after_s() > 0)) throw ConfigError("session.failover_after_s must be > 0");
  if (!(config.connect_timeout_s() > 0)) throw ConfigError("session.connect_timeout_s must be > 0");
  if (!(config.heartbeat_s() > 0)) throw ConfigError("session.heartbeat_s must be > 0");
  tls_ = tls::Configured(config.tls());
  if (tls_) {
    tls::Context::Client(config.tls());  // the files are readable and match (ConfigError if not)
  } else if (!config.insecure_no_tls()) {
    for (const auto& s : config.server())
      if (!IsLoopbackHost(s.host()) && !ResolvesToLoopbackOnly(s.host(), config.hosts_file()))
        throw ConfigError("session.server " + s.host() +
                          " is not on this machine and session.tls is not configured: give "
                          "session.tls.ca_file, cert_file and key_file (deploy/README.md, "
                          "\"Certificates\"), or session.insecure_no_tls for development");
  }
  robot_id_ = config.robot_id();
  if (robot_id_.empty()) {
    char host[256] = {0};
    ::gethostname(host, sizeof host - 1);
    robot_id_ = std::string(host) + "/" + robot.name();
  }
  hello_.set_protocol_version(wire::kProtocolVersion);
  hello_.set_client_name("morphd-robot " + robot.name());
  *hello_.mutable_profile() = robot.profile();
  hello_.set_credential(config.credential());
  hello_.set_layout_version(obs::kLayoutVersion);
  hello_.set_robot_name(robot.name());
}

ClientSession::~ClientSession() { Stop(); }

void ClientSession::Start() {
  if (running_) return;
  if (!tls_ && config_.insecure_no_tls())
    log::Get("session")->warn("INSECURE: session.insecure_no_tls: the control plane is plaintext and "
                              "the server unauthenticated; development only");
  udp_.Open("0.0.0.0", 0);
  running_ = true;
  thread_ = std::thread([this] { ControlLoop(); });
}

void ClientSession::Stop() {
  if (!running_.exchange(false)) return;
  if (thread_.joinable()) thread_.join();
  udp_.Close();
}

uint64_t ClientSession::session_id() const {
  std::lock_guard<std::mutex> lock(mu_);
  return live_.id;
}

SessionCounters ClientSession::counters() const {
  std::lock_guard<std::mutex> lock(mu_);
  return counters_;
}

std::string ClientSession::server_address() const {
  std::lock_guard<std::mutex> lock(mu_);
  return server_address_;
}

std::vector<ClientSession::Candidate> ClientSession::Candidates() {
  std::vector<Candidate> out;
  for (int i = 0; i < config_.server_size(); ++i) {
    const auto& ep = config_.server(i);
    try {
      auto addresses = ResolveAllIpv4(ep.host(), static_cast<uint16_t>(ep.tcp_port()),
                                      config_.hosts_file());
      if (config_.spread()) RendezvousOrder(robot_id_, &addresses);
      for (const auto& a : addresses) out.push_back({i, a});
    } catch (const std::exception& e) {
      std::lock_guard<std::mutex> lock(mu_);
      const uint64_t k = ++counters_.connect_failures;
      if (k <= 3 || k % 50 == 0)
        log::Get("session")->warn("no session with {}:{}: {} (failure #{})", ep.host(),
                                  ep.tcp_port(), e.what(), k);
    }
  }
  return out;
}

void ClientSession::ControlLoop() {
  auto logger = log::Get("session");
  double backoff = config_.backoff_initial_s();
  bool had_session = false;
  sockaddr_in last{};  // where the last session ran: tried last on the next pass
  while (running_) {
    // One pass over every address, resolved afresh, starting after the one just left.
    const std::vector<Candidate> c = Candidates();
    size_t start = 0;
    for (size_t i = 0; had_session && i < c.size(); ++i)
      if (c[i].address.sin_addr.s_addr == last.sin_addr.s_addr &&
          c[i].address.sin_port == last.sin_port)
        start = i + 1;
    bool opened = false;
    for (size_t k = 0; k < c.size() && running_ && !opened; ++k) {
      const Candidate& cand = c[(start + k) % c.size()];
      const bool moved = had_session && (cand.address.sin_addr.s_addr != last.sin_addr.s_addr ||
                                         cand.address.sin_port != last.sin_port);
      server_index_ = cand.endpoint;
      {
        std::lock_guard<std::mutex> lock(mu_);
        server_address_ = FormatAddress(cand.address);
        // A session with a token keeps its observations going, to the replica tried now (the
        // fleet's replicas share their UDP port), which can answer them before any Hello.
        // Never back to the replica the session just left.
        if (live_.orphan && live_.id != 0 && moved) live_.udp.sin_addr = cand.address.sin_addr;
      }
      if (k > 0 || moved)
        logger->info("trying server {} ({}:{} at {}) next", cand.endpoint,
                     config_.server(cand.endpoint).host(), config_.server(cand.endpoint).tcp_port(),
                     FormatAddress(cand.address));
      opened = RunSession(cand, moved);  // returns when that session ends
      if (opened) {
        had_session = true;
        last = cand.address;
        backoff = config_.backoff_initial_s();
      }
    }
    if (opened || !running_) continue;
    // Nothing answered in a whole pass: wait the back-off, in small slices so that Stop()
    // stays prompt.
    const double until = MonotonicSeconds() + backoff;
    while (running_ && MonotonicSeconds() < until)
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    backoff = std::min(2 * backoff, config_.backoff_max_s());
  }
  server_index_ = -1;
  std::lock_guard<std::mutex> lock(mu_);
  server_address_.clear();
  live_.id = 0;
  live_.orphan = false;
  live_.token.clear();
}

bool ClientSession::RunSession(const Candidate& c, bool moved) {
  const auto& ep = config_.server(c.endpoint);
  const sockaddr_in tcp = c.address;
  const std::string address = FormatAddress(tcp);
  const std::string named = ep.host() + ":" + std::to_string(ep.tcp_port());
  const std::string where = named == address ? named : named + " (" + address + ")";
  ControlStream cs;
  if (!Connect(c, where, &cs)) return false;
  wire::FrameReader reader;
  proto::SessionInfo si;
  if (!AskForSession(where, &cs, &reader, &si)) {
    cs.Close();
    return false;
  }
  {
    std::lock_guard<std::mutex> lock(mu_);
    live_.id = si.session_id();
    std::memcpy(live_.key.data(), si.session_key().data(), wire::kKeySize);
    live_.udp = tcp;
    live_.udp.sin_port = htons(static_cast<uint16_t>(si.udp_port()));
    live_.token = si.session_token();
    live_.orphan = false;
    ++live_.generation;
    ++counters_.sessions;
    if (moved) ++counters_.failovers;
  }
  unanswered_since_s_ = 0;
  active_ = true;
  log::Get("session")->info("{} session opened with {} (model {}, deadline {} ms, UDP {})",
                            log::SessionTag(si.session_id()), where, si.model_identity(),
                            si.deadline_ms(), si.udp_port());
  const std::string why = KeepSession(&cs, &reader, si);
  if (!running_) {
    proto::ControlMessage bye;
    bye.mutable_goodbye()->set_reason("robot daemon stopping");
    cs.Send(bye, 0.05);
  }
  active_ = false;
  {
    std::lock_guard<std::mutex> lock(mu_);
    if (running_ && !live_.token.empty()) live_.orphan = true;  // any replica may answer it
    else live_.id = 0;
  }
  cs.Close();
  auto logger = log::Get("session");
  if (running_) logger->warn("{} session with {} ended: {}", log::SessionTag(si.session_id()), where, why);
  else logger->info("{} session with {} ended: {}", log::SessionTag(si.session_id()), where, why);
  return true;
}

bool ClientSession::Connect(const Candidate& c, const std::string& where, ControlStream* cs) {
  auto logger = log::Get("session");
  const auto& ep = config_.server(c.endpoint);
  if (!tls_ && !config_.insecure_no_tls() && !IsLoopbackAddress(c.address)) {
    // The name resolved beyond this machine since the config was checked: no plaintext key.
    std::lock_guard<std::mutex> lock(mu_);
    const uint64_t k = ++counters_.connect_failures;
    if (k <= 3 || k % 50 == 0)
      logger->error("no session with {}: not on this machine and session.tls is not configured", where);
    return false;
  }
  std::string err;
  const int fd = ConnectTcp(c.address, config_.connect_timeout_s(), &err);
  if (fd < 0) {
    std::lock_guard<std::mutex> lock(mu_);
    const uint64_t k = ++counters_.connect_failures;
    if (k <= 3 || k % 50 == 0) logger->warn("no session with {}: cannot connect (failure #{}): {}", where, k, err);
    return false;
  }
  cs->fd = fd;
  if (!tls_) return true;
  // The files are read again for every connection: rotated certificates are used at once.
  try {
    cs->tls = std::make_unique<tls::ClientChannel>(tls::Context::Client(config_.tls()));
    if (!cs->tls->Handshake(fd, ep.host(), config_.connect_timeout_s(), &err)) throw ConfigError(err);
  } catch (const std::exception& e) {
    std::lock_guard<std::mutex> lock(mu_);
    const uint64_t k = ++counters_.connect_failures;
    if (k <= 3 || k % 50 == 0)
      logger->error("no session with {}: TLS (failure #{}): {}", where, k, e.what());
    cs->Close();
    return false;
  }
  return true;
}

bool ClientSession::AskForSession(const std::string& where, ControlStream* cs,
                                  wire::FrameReader* reader, proto::SessionInfo* si) {
  auto logger = log::Get("session");
  proto::ControlMessage hello;
  *hello.mutable_hello() = hello_;
  if (!cs->Send(hello, config_.connect_timeout_s())) {
    logger->warn("no session with {}: sending the hello failed", where);
    return false;
  }
  std::string frame;
  const double hello_end = MonotonicSeconds() + config_.connect_timeout_s();
  bool got = false;
  while (!got) {
    const double left = hello_end - MonotonicSeconds();
    if (left <= 0 || !cs->Pump(reader, left)) {
      const std::string err = cs->error();
      std::lock_guard<std::mutex> lock(mu_);
      const uint64_t k = ++counters_.connect_failures;
      if (err.empty())
        logger->warn("no session with {}: no reply within {:.2f} s", where, config_.connect_timeout_s());
      else if (k <= 3 || k % 50 == 0)
        logger->error("no session with {}: TLS: the server ended the connection before answering, "
                      "e.g. refusing this robot's certificate (failure #{}): {}",
                      where, k, err);
      return false;
    }
    const auto r = reader->Next(&frame);
    if (r == wire::FrameReader::Result::kOversized) {
      logger->warn("no session with {}: oversized frame", where);
      return false;
    }
    if (r == wire::FrameReader::Result::kFrame) got = true;
  }
  proto::ControlMessage msg;
  if (!msg.ParseFromString(frame) || (!msg.has_session() && !msg.has_refusal())) {
    logger->warn("no session with {}: reply to the hello is neither SessionInfo nor Refusal", where);
    return false;
  }
  if (msg.has_refusal()) {
    std::lock_guard<std::mutex> lock(mu_);
    ++counters_.refusals;
    const auto& rf = msg.refusal();
    if (Retryable(rf.code()))
      logger->warn("no session with {}: refused ({}): {}; retrying later", where,
                   proto::RefusalCode_Name(rf.code()), rf.message());
    else
      logger->error("no session with {}: refused ({}): {}; check this robot's configuration", where,
                    proto::RefusalCode_Name(rf.code()), rf.message());
    return false;
  }
  *si = msg.session();
  if (si->session_key().size() != wire::kKeySize || si->session_id() == 0 || si->udp_port() == 0 ||
      si->udp_port() > 65535) {
    logger->warn("no session with {}: SessionInfo without a valid key, id or UDP port", where);
    return false;
  }
  return true;
}

std::string ClientSession::KeepSession(ControlStream* cs, wire::FrameReader* reader,
                                       const proto::SessionInfo& si) {
  auto logger = log::Get("session");
  const double heartbeat = std::min(config_.heartbeat_s(),
                                    si.heartbeat_interval_ms() > 0 ? si.heartbeat_interval_ms() / 2000.0
                                                                   : config_.heartbeat_s());
  double next_beat = MonotonicSeconds();
  std::string frame;
  proto::ControlMessage msg;
  while (running_) {
    if (MonotonicSeconds() >= next_beat) {
      proto::ControlMessage hb;
      hb.mutable_heartbeat()->set_client_time_us(NowUs());
      if (!cs->Send(hb, 0.1)) return "heartbeat send failed";
      next_beat = MonotonicSeconds() + heartbeat;
    }
    if (!cs->Pump(reader, 0.01)) return "server closed the connection";
    for (;;) {
      const auto r = reader->Next(&frame);
      if (r == wire::FrameReader::Result::kNeedMore) break;
      if (r == wire::FrameReader::Result::kOversized || !msg.ParseFromString(frame))
        return "malformed frame from server";
      if (msg.has_goodbye()) return "server said goodbye: " + msg.goodbye().reason();
      if (msg.has_notice())
        logger->info("{} notice {}: {}", log::SessionTag(si.session_id()),
                     proto::NoticeKind_Name(msg.notice().kind()), msg.notice().message());
      if (msg.has_notice() && msg.notice().kind() == proto::NOTICE_SHUTTING_DOWN)
        return "server draining: moving to the next server";  // fails over like a goodbye
    }
    const double since = unanswered_since_s_.load();
    const double silent = since > 0 ? MonotonicSeconds() - since : 0;
    if (silent > config_.failover_after_s()) return fmt::format("no answers for {:.2f} s", silent);
  }
  return "stopped";
}

std::optional<obs::Action> ClientSession::Exchange(const obs::PolicyInput& input, double deadline_s) {
  Live live;
  {
    std::lock_guard<std::mutex> lock(mu_);
    live = live_;
  }
  auto count = [this](uint64_t SessionCounters::*field) {
    std::lock_guard<std::mutex> lock(mu_);
    ++(counters_.*field);
  };
  if (live.id == 0) {
    count(&SessionCounters::late);
    return std::nullopt;
  }
  if (live.generation != seen_generation_) {
    seen_generation_ = live.generation;
    sequence_ = 0;  // a new session numbers its observations afresh
  }
  obs_.Clear();
  obs_.set_sequence(++sequence_);
  obs_.set_client_send_time_us(NowUs());
  for (float v : input.history) obs_.add_history(v);
  for (float v : input.command) obs_.add_command(v);
  for (float v : input.gait) obs_.add_gait(v);
  if (!live.token.empty()) obs_.set_session_token(live.token);
  obs_.SerializeToString(&payload_);
  wire::SealDatagram(wire::DatagramKind::kObservation, live.id, live.key, payload_, &out_);
  if (!transport_->SendTo(live.udp, std::span<const uint8_t>(
                                       reinterpret_cast<const uint8_t*>(out_.data()), out_.size()))) {
    count(&SessionCounters::late);
    return std::nullopt;
  }
  count(&SessionCounters::sent);
  if (unanswered_since_s_.load() == 0) unanswered_since_s_ = MonotonicSeconds();
  uint8_t buf[wire::kMaxDatagram + 1];
  while (true) {
    const double left = deadline_s - MonotonicSeconds();
    if (left <= 0) break;
    const long n = transport_->Receive(buf, left, nullptr);
    if (n <= 0) continue;
    const auto d = std::span<const uint8_t>(buf, std::min<size_t>(n, sizeof buf));
    wire::DatagramHeader h;
    std::string_view pl;
    if (static_cast<size_t>(n) > wire::kMaxDatagram ||
        wire::PeekDatagram(d, wire::DatagramKind::kAction, &h) != wire::DatagramError::kNone ||
        h.session_id != live.id || wire::OpenDatagram(d, live.key, &pl) != wire::DatagramError::kNone ||
        !action_.ParseFromArray(pl.data(), static_cast<int>(pl.size()))) {
      count(&SessionCounters::garbage);
      continue;
    }
    if (action_.sequence() != sequence_) {
      // An answer to an older tick arriving after its deadline (that tick was counted late),
      // or a sequence this session never sent.
      count(action_.sequence() < sequence_ ? &SessionCounters::stale : &SessionCounters::garbage);
      continue;
    }
    const bool usable = (action_.status() == proto::ACTION_OK ||
                         action_.status() == proto::ACTION_DEGRADED) &&
                        action_.joint_targets_size() == obs::kActionDim;
    if (!usable) {
      count(&SessionCounters::error_status);
      return std::nullopt;
    }
    obs::Action a;
    for (int j = 0; j < obs::kActionDim; ++j) a[j] = action_.joint_targets(j);
    unanswered_since_s_ = 0;
    count(&SessionCounters::answered);
    return a;
  }
  count(&SessionCounters::late);
  return std::nullopt;
}

}  // namespace morphd::clients
