#include "server/server.h"

#include <asio/post.hpp>
#include <asio/read_until.hpp>
#include <asio/strand.hpp>
#include <asio/write.hpp>
#include <sys/socket.h>

#include <google/protobuf/util/message_differencer.h>

#include <cerrno>
#include <chrono>
#include <set>

#include "proto/logging.h"
#include "proto/textproto.h"
#include "server/control.h"
#include "server/data_plane.h"

namespace morphd::server {
namespace {

using asio::ip::tcp;
using asio::ip::udp;

}  // namespace

// One HTTP exchange on the metrics port: read the request head (<= 8 KiB, 2 s), answer
// /metrics (or /) with the Prometheus text, /healthz and /readyz with 200 or 503 and the
// reason, anything else 404, then close.
class MetricsExchange : public std::enable_shared_from_this<MetricsExchange> {
 public:
  MetricsExchange(tcp::socket s, const Server* server)
      : socket_(std::move(s)), timer_(socket_.get_executor()), server_(server) {}
  void Start() {
    timer_.expires_after(std::chrono::seconds(2));
    timer_.async_wait([self = shared_from_this()](const std::error_code& ec) {
      if (!ec) {
        std::error_code e;
        self->socket_.close(e);
      }
    });
    asio::async_read_until(socket_, asio::dynamic_buffer(request_, 8192), "\r\n\r\n",
                           [self = shared_from_this()](const std::error_code& ec, size_t) {
                             self->OnRequest(ec);
                           });
  }

 private:
  void OnRequest(const std::error_code& ec) {
    if (ec) {
      Close();
      return;
    }
    std::string body, status = "200 OK", why;
    const auto is = [&](const char* path) {
      return request_.rfind(std::string("GET ") + path + " ", 0) == 0;
    };
    if (is("/metrics") || is("/")) {
      body = server_->metrics().Render();
    } else if (is("/healthz") || is("/readyz")) {
      const bool ok = is("/healthz") ? server_->Live(&why) : server_->Ready(&why);
      if (!ok) status = "503 Service Unavailable";
      body = (ok ? std::string("ok") : why) + "\n";
    } else {
      status = "404 Not Found";
      body = "morphd: only GET /metrics, /healthz and /readyz are served here\n";
    }
    response_ = "HTTP/1.0 " + status +
                "\r\nContent-Type: text/plain; version=0.0.4\r\nContent-Length: " +
                std::to_string(body.size()) + "\r\nConnection: close\r\n\r\n" + body;
    asio::async_write(socket_, asio::buffer(response_),
                      [self = shared_from_this()](const std::error_code&, size_t) { self->Close(); });
  }
  void Close() {
    std::error_code e;
    socket_.shutdown(tcp::socket::shutdown_both, e);
    socket_.close(e);
    timer_.cancel();
  }
  tcp::socket socket_;
  asio::steady_timer timer_;
  const Server* server_;
  std::string request_, response_;
};

namespace {

asio::ip::address Address(const std::string& s) {
  std::error_code ec;
  auto a = asio::ip::make_address(s, ec);
  if (ec) throw ConfigError("bind_address: '" + s + "' is not an IP address");
  return a;
}

uint16_t Port(int p, const char* name) {
  if (p < 0 || p > 65535)
    throw ConfigError(std::string(name) + " must be in 0..65535, got " + std::to_string(p));
  return static_cast<uint16_t>(p);
}

void OpenAcceptor(tcp::acceptor& a, const tcp::endpoint& ep, const char* what) {
  std::error_code ec;
  a.open(ep.protocol(), ec);
  if (!ec) a.set_option(asio::socket_base::reuse_address(true), ec);
  if (!ec) a.bind(ep, ec);
  if (!ec) a.listen(asio::socket_base::max_listen_connections, ec);
  if (ec)
    throw std::system_error(ec, std::string("cannot listen on ") + what + " " +
                                    ep.address().to_string() + ":" + std::to_string(ep.port()));
}

}  // namespace

// --- TLS material --------------------------------------------------------------------------

std::string ServerTls::Check(const std::string& identity, const std::string& robot_name,
                             const proto::RobotProfile& profile) const {
  for (const auto& r : allow.robot()) {
    if (r.identity() != identity) continue;
    if (r.robot() != robot_name)
      return "identity '" + identity + "' may claim robot '" + r.robot() + "', not '" + robot_name + "'";
    if (r.has_profile() && !google::protobuf::util::MessageDifferencer::Equals(r.profile(), profile))
      return "identity '" + identity + "' sent a profile other than the one pinned for it";
    return "";
  }
  return "certificate identity '" + identity + "' is not on the allow list";
}

std::shared_ptr<const ServerTls> LoadTls(const proto::ServeConfig& c) {
  auto t = std::make_shared<ServerTls>();
  t->context = tls::Context::Server(c.tls());
  SSL_CTX_up_ref(t->context->native());  // asio's context owns one reference
  t->asio = std::make_shared<asio::ssl::context>(t->context->native());
  if (c.allow_list().empty())
    throw ConfigError("allow_list: with tls, a file of the robot identities allowed is needed");
  LoadTextProtoFile(c.allow_list(), &t->allow);
  std::set<std::string> seen;
  for (int i = 0; i < t->allow.robot_size(); ++i) {
    const auto& r = t->allow.robot(i);
    const std::string where = c.allow_list() + ": robot[" + std::to_string(i) + "]";
    if (r.identity().empty() || r.robot().empty())
      throw ConfigError(where + ": identity and robot must both be set");
    if (!seen.insert(r.identity()).second)
      throw ConfigError(where + ": identity '" + r.identity() + "' is listed twice");
  }
  return t;
}

// --- ServerCore ----------------------------------------------------------------------------

std::shared_ptr<const ServerTls> ServerCore::Tls() {
  std::lock_guard<std::mutex> lock(tls_mutex);
  return tls;
}

void ServerCore::SetTls(std::shared_ptr<const ServerTls> t) {
  std::lock_guard<std::mutex> lock(tls_mutex);
  tls = std::move(t);
}

void ServerCore::Broadcast(const proto::ControlMessage& m) {
  std::lock_guard<std::mutex> lock(connections_mutex);
  for (auto& [n, w] : connections)
    if (auto c = w.lock()) c->Send(m);
}

void ServerCore::GoodbyeAll(const std::string& reason) {
  proto::ControlMessage bye;
  bye.mutable_goodbye()->set_reason(reason);
  std::lock_guard<std::mutex> lock(connections_mutex);
  for (auto& [n, w] : connections)
    if (auto c = w.lock()) c->SendAndClose(bye, proto::REFUSAL_SHUTTING_DOWN);
}

bool ServerCore::AddPending(const std::string& address, std::string* why) {
  std::lock_guard<std::mutex> lock(pending.mutex);
  if (pending.total >= config.max_pending_connections()) {
    *why = "too many connections awaiting a Hello (" +
           std::to_string(config.max_pending_connections()) + " in total)";
    return false;
  }
  int& mine = pending.by_address[address];
  if (mine >= config.max_pending_per_address()) {
    *why = "too many connections awaiting a Hello from " + address + " (" +
           std::to_string(config.max_pending_per_address()) + ")";
    return false;
  }
  ++mine;
  ++pending.total;
  metrics.pending_connections.store(pending.total, std::memory_order_relaxed);
  return true;
}

void ServerCore::RemovePending(const std::string& address) {
  std::lock_guard<std::mutex> lock(pending.mutex);
  auto it = pending.by_address.find(address);
  if (it == pending.by_address.end()) return;
  if (--it->second <= 0) pending.by_address.erase(it);
  --pending.total;
  metrics.pending_connections.store(pending.total, std::memory_order_relaxed);
}

size_t ServerCore::open_connections() {
  std::lock_guard<std::mutex> lock(connections_mutex);
  return connections.size();
}

// --- Server --------------------------------------------------------------------------------

Server::Server(const proto::ServeConfig& config, std::shared_ptr<const models::Policy> policy)
    : work_(asio::make_work_guard(io_)),
      acceptor_(io_),
      metrics_acceptor_(io_),
      udp_(io_),
      load_timer_(io_),
      accept_timer_(io_) {
  core_.config = config;
  if (config.net_threads() < 1 || config.net_threads() > 64)
    throw ConfigError("net_threads must be in 1..64, got " + std::to_string(config.net_threads()));
  if (config.max_sessions() < 1)
    throw ConfigError("max_sessions must be >= 1, got " + std::to_string(config.max_sessions()));
  if (config.session_timeout_ms() < 10 || config.hello_timeout_ms() < 10)
    throw ConfigError("session_timeout_ms and hello_timeout_ms must be >= 10");
  if (config.max_pending_connections() < 1 || config.max_pending_per_address() < 1)
    throw ConfigError("max_pending_connections and max_pending_per_address must be >= 1");
  if (!(config.min_deadline_ms() > 0 && config.min_deadline_ms() <= config.scheduler().deadline_ms()))
    throw ConfigError("min_deadline_ms must be in (0, scheduler.deadline_ms], got " +
                      std::to_string(config.min_deadline_ms()));
  if (config.drain_timeout_ms() < 0 || config.drain_timeout_ms() > 600000)
    throw ConfigError("drain_timeout_ms must be in 0..600000, got " +
                      std::to_string(config.drain_timeout_ms()));
  if (config.session_token_ttl_s() < 1)
    throw ConfigError("session_token_ttl_s must be >= 1, got " + std::to_string(config.session_token_ttl_s()));
  if (!config.fleet_secret_file().empty())
    core_.fleet_secret = std::make_unique<const FleetSecret>(FleetSecret::Load(config.fleet_secret_file()));
  const auto addr = Address(config.bind_address());
  core_.plain_context = std::make_shared<asio::ssl::context>(asio::ssl::context::tls_server);
  if (tls::Configured(config.tls())) {
    core_.SetTls(LoadTls(config));
  } else if (!addr.is_loopback() && !config.insecure_no_tls()) {
    throw ConfigError("bind_address " + config.bind_address() +
                      " reaches beyond loopback but no TLS material is configured: set tls.ca_file, "
                      "tls.cert_file, tls.key_file and allow_list (deploy/README.md, "
                      "\"Certificates\"), bind 127.0.0.1, or pass --insecure_no_tls (development only)");
  }
  core_.scheduler = std::make_unique<Scheduler>(config.scheduler(), std::move(policy),
                                                &core_.metrics, this);
  core_.scheduler->SetReloadCallback([this](const std::string& identity) {
    proto::ControlMessage m;
    m.mutable_notice()->set_kind(proto::NOTICE_MODEL_RELOADED);
    m.mutable_notice()->set_message("model reloaded: " + identity);
    m.mutable_notice()->set_model_identity(identity);
    core_.Broadcast(m);
  });
  OpenAcceptor(acceptor_, tcp::endpoint(addr, Port(config.tcp_port(), "tcp_port")), "tcp_port");
  tcp_port_ = acceptor_.local_endpoint().port();
  std::error_code ec;
  const udp::endpoint uep(addr, Port(config.udp_port(), "udp_port"));
  udp_.open(uep.protocol(), ec);
  if (!ec) udp_.bind(uep, ec);
  if (ec) throw std::system_error(ec, "cannot bind udp_port " + std::to_string(uep.port()));
  // Room for bursts of a large fleet
  udp_.set_option(asio::socket_base::receive_buffer_size(4 << 20), ec);
  udp_.set_option(asio::socket_base::send_buffer_size(4 << 20), ec);
  core_.udp_port = udp_.local_endpoint().port();
  udp_fd_ = udp_.native_handle();
  if (config.metrics_port() >= 0) {
    OpenAcceptor(metrics_acceptor_,
                 tcp::endpoint(addr, Port(config.metrics_port(), "metrics_port")), "metrics_port");
    metrics_port_ = metrics_acceptor_.local_endpoint().port();
  }
}

Server::~Server() { Shutdown(); }

void Server::Start() {
  std::lock_guard<std::mutex> lock(shutdown_mutex_);
  if (started_) return;
  started_ = true;
  core_.scheduler->Start();
  Accept();
  if (metrics_acceptor_.is_open()) AcceptMetrics();
  Receive();
  WatchLoad();
  for (int i = 0; i < core_.config.net_threads(); ++i)
    threads_.emplace_back([this] { io_.run(); });
  const auto tls = core_.Tls();
  log::Get("server")->info(
      "serving {} on tcp {} udp {} metrics {} ({} net threads, {} scheduler shard{} of max batch {}, "
      "control plane {})",
      core_.scheduler->policy()->identity(), tcp_port_, core_.udp_port,
      metrics_port_ ? std::to_string(metrics_port_) : std::string("off"), core_.config.net_threads(),
      core_.scheduler->shards(), core_.scheduler->shards() == 1 ? "" : "s", core_.scheduler->max_batch(),
      tls ? "TLS 1.3, " + std::to_string(tls->allow.robot_size()) + " robots allowed"
          : std::string("PLAINTEXT"));
  if (!tls && !acceptor_.local_endpoint().address().is_loopback())
    log::Get("server")->warn(
        "INSECURE: --insecure_no_tls: the control plane on {} is plaintext and unauthenticated; "
        "session keys cross the network in the clear. Development only.",
        core_.config.bind_address());
}

void Server::Accept() {
  acceptor_.async_accept(asio::make_strand(io_), [this](const std::error_code& ec, tcp::socket s) {
    if (ec == asio::error::operation_aborted || !acceptor_.is_open()) return;
    if (ec) {
      OnAcceptError(ec);
      return;
    }
    accept_backoff_ms_ = 0;
    Admit(std::move(s));
    Accept();
  });
}

void Server::Admit(tcp::socket s) {
  std::error_code ec;
  const auto ep = s.remote_endpoint(ec);
  const std::string address = ec ? std::string("?") : ep.address().to_string();
  std::string why;
  if (core_.AddPending(address, &why)) {
    std::make_shared<ControlConnection>(std::move(s), &core_, core_.next_connection++, address,
                                        core_.Tls())
        ->Start();
    return;
  }
  // Over the bound: one refusal frame if the socket takes it now, then closed; no read, no timer.
  core_.metrics.connections_refused.fetch_add(1, std::memory_order_relaxed);
  proto::ControlMessage m;
  m.mutable_refusal()->set_code(proto::REFUSAL_SERVER_FULL);
  m.mutable_refusal()->set_message(why);
  std::string frame;
  wire::AppendFrame(m, &frame);
  if (!core_.Tls())  // a TLS peer could not read a plaintext frame: it just sees the close
    (void)::send(s.native_handle(), frame.data(), frame.size(), MSG_DONTWAIT | MSG_NOSIGNAL);
  s.shutdown(tcp::socket::shutdown_both, ec);
  s.close(ec);
  if (refused_log_.Allow(Clock::now()))
    log::Get("server")->warn("connection refused: {}{}", why, refused_log_.Suppressed());
}

void Server::OnAcceptError(const std::error_code& ec) {
  core_.metrics.accept_errors.fetch_add(1, std::memory_order_relaxed);
  if (accept_log_.Allow(Clock::now()))
    log::Get("server")->warn("accept failed: {}{}", ec.message(), accept_log_.Suppressed());
  // Out of descriptors or memory, the pending connection stays in the backlog and accept fails
  // again at once: wait (10 ms doubling to 1 s) instead of spinning. Other errors concern only
  // the one connection (it was reset before we took it): go on.
  const int e = ec.value();
  const bool resources = ec.category() == asio::system_category() &&
                         (e == EMFILE || e == ENFILE || e == ENOBUFS || e == ENOMEM);
  if (!resources) {
    Accept();
    return;
  }
  accept_backoff_ms_ = accept_backoff_ms_ == 0 ? 10 : std::min(2 * accept_backoff_ms_, 1000);
  accept_timer_.expires_after(std::chrono::milliseconds(accept_backoff_ms_));
  accept_timer_.async_wait([this](const std::error_code& e2) {
    if (!e2 && acceptor_.is_open()) Accept();
  });
}

bool Server::LogLimit::Allow(Clock::time_point now) {
  if (now - window_start_ < std::chrono::seconds(10) && window_start_ != Clock::time_point{}) {
    ++suppressed_;
    return false;
  }
  window_start_ = now;
  return true;
}

std::string Server::LogLimit::Suppressed() {
  std::string s;
  if (suppressed_ > 0) s = " (and " + std::to_string(suppressed_) + " more in the last 10 s)";
  suppressed_ = 0;
  return s;
}

void Server::AcceptMetrics() {
  metrics_acceptor_.async_accept(asio::make_strand(io_),
                                 [this](const std::error_code& ec, tcp::socket s) {
                                   if (ec == asio::error::operation_aborted ||
                                       !metrics_acceptor_.is_open())
                                     return;
                                   if (!ec)
                                     std::make_shared<MetricsExchange>(std::move(s), this)
                                         ->Start();
                                   AcceptMetrics();
                                 });
}

void Server::Receive() {
  udp_.async_receive_from(asio::buffer(rx_buf_), rx_from_,
                          [this](const std::error_code& ec, size_t n) {
                            if (ec == asio::error::operation_aborted || !udp_.is_open()) return;
                            if (!ec) OnDatagram(n);
                            Receive();
                          });
}

void Server::OnDatagram(size_t n) {
  const auto received = Clock::now();
  if (n > wire::kMaxDatagram) {  // the buffer is one byte longer than the limit
    core_.metrics.CountDrop(DropReason::kTooLong);
    return;
  }
  TokenIntake tokens;
  if (core_.fleet_secret) {
    tokens.secret = core_.fleet_secret.get();
    tokens.sessions = &core_.sessions;
    tokens.max_sessions = static_cast<size_t>(core_.config.max_sessions());
    tokens.scheduler = core_.scheduler.get();
    tokens.now_unix_s = UnixSeconds();
  }
  const Intake in = TakeDatagram(std::span<const uint8_t>(rx_buf_.data(), n), core_.sessions,
                                 received, &rx_obs_, &rx_req_, core_.fleet_secret ? &tokens : nullptr);
  if (in.from_token)
    log::Get("server")->info("{} session served from its token (robot {}, model {}, opened by another replica)",
                             log::SessionTag(rx_req_.session->id), rx_req_.session->robot_name,
                             rx_req_.session->model_identity);
  switch (in.kind) {
    case Intake::Kind::kRefused: {
      const proto::Action a = ErrorAnswer(rx_req_, proto::ACTION_SESSION_REFUSED, in.detail);
      core_.metrics.CountReply(a.status());
      SendAction(*rx_req_.session, rx_from_, a);
      break;
    }
    case Intake::Kind::kDrop:
      core_.metrics.CountDrop(in.drop);
      break;
    case Intake::Kind::kInvalid: {
      const proto::Action a = ErrorAnswer(rx_req_, proto::ACTION_INVALID_OBSERVATION, in.detail);
      core_.metrics.CountReply(a.status());
      SendAction(*rx_req_.session, rx_from_, a);
      break;
    }
    case Intake::Kind::kRequest: {
      rx_req_.reply_to = rx_from_;
      if (core_.draining.load()) {
        const proto::Action a = ErrorAnswer(rx_req_, proto::ACTION_SHUTTING_DOWN, "");
        core_.metrics.CountReply(a.status());
        SendAction(*rx_req_.session, rx_from_, a);
        break;
      }
      core_.metrics.requests.fetch_add(1, std::memory_order_relaxed);
      if (!core_.scheduler->Submit(rx_req_)) {
        const proto::Action a = ErrorAnswer(rx_req_, proto::ACTION_SHED, "overloaded: request queue full");
        rx_req_.session->shed.fetch_add(1, std::memory_order_relaxed);
        rx_req_.session->queue_full.fetch_add(1, std::memory_order_relaxed);
        core_.metrics.CountReply(a.status());
        SendAction(*rx_req_.session, rx_from_, a);
      }
      break;
    }
  }
  rx_req_.session.reset();
}

void Server::SendAction(const Session& session, const udp::endpoint& to, const proto::Action& a) {
  // Any thread: a plain sendto on the bound socket's descriptor (datagram sends are atomic).
  thread_local std::string payload, datagram;
  a.SerializeToString(&payload);
  wire::SealDatagram(wire::DatagramKind::kAction, session.id, session.key, payload, &datagram);
  const ssize_t r = ::sendto(udp_fd_, datagram.data(), datagram.size(), MSG_DONTWAIT, to.data(),
                             static_cast<socklen_t>(to.size()));
  if (r < 0) core_.metrics.CountDrop(DropReason::kSendFailed);
}

void Server::WatchLoad() {
  // Every 250 ms: shedding or degrading in the last tick sets the state; 2 s calm resets it.
  // Only what the server's load causes counts: a full request queue for anyone, and misses or
  // degraded replies of sessions at the server's deadline. A robot that asked for a tighter
  // deadline learns about its own misses from its replies; they never change what the other
  // robots are told.
  load_timer_.expires_after(std::chrono::milliseconds(250));
  load_timer_.async_wait([this](const std::error_code& ec) {
    if (ec || core_.draining.load()) return;
    bool shed = false, degraded = false;
    // Sessions made from tokens end when idle for session_timeout_ms or at their expiry.
    const int64_t now_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                               Clock::now().time_since_epoch()).count();
    const uint64_t now_unix = UnixSeconds();
    int64_t from_tokens = 0;
    for (const auto& s : core_.sessions.All()) {
      if (!s->from_token) continue;
      if (now_ms - s->last_seen_ms.load(std::memory_order_relaxed) > core_.config.session_timeout_ms() ||
          now_unix >= s->expires_unix_s) {
        core_.sessions.Remove(s->id);
        log::Get("server")->info("{} token session ended ({})", log::SessionTag(s->id),
                                 now_unix >= s->expires_unix_s ? "token expired" : "idle");
      } else {
        ++from_tokens;
      }
    }
    core_.metrics.token_sessions.store(from_tokens);
    for (const auto& s : core_.sessions.All()) {
      const uint64_t sh = s->shed.load(std::memory_order_relaxed);
      const uint64_t dg = s->degraded.load(std::memory_order_relaxed);
      const uint64_t qf = s->queue_full.load(std::memory_order_relaxed);
      if (qf > s->watched_queue_full || (!s->own_deadline && sh > s->watched_shed)) shed = true;
      if (!s->own_deadline && dg > s->watched_degraded) degraded = true;
      s->watched_shed = sh;
      s->watched_degraded = dg;
      s->watched_queue_full = qf;
    }
    const auto before = core_.state.load();
    proto::ServerState now = before;
    if (shed) {
      now = proto::SERVER_SHEDDING;
      calm_ticks_ = 0;
    } else if (degraded) {
      if (before != proto::SERVER_SHEDDING) now = proto::SERVER_DEGRADED;
      calm_ticks_ = 0;
    } else if (++calm_ticks_ >= 8) {
      now = proto::SERVER_SERVING;
    }
    if (now != before) {
      core_.state.store(now);
      proto::ControlMessage msg;
      if (now == proto::SERVER_SHEDDING) {
        msg.mutable_notice()->set_kind(proto::NOTICE_SHEDDING_LOAD);
        msg.mutable_notice()->set_message("overloaded: some requests are refused (ACTION_SHED)");
        log::Get("server")->warn("overloaded: shedding requests");
      } else if (now == proto::SERVER_SERVING) {
        msg.mutable_notice()->set_kind(proto::NOTICE_LOAD_NORMAL);
        msg.mutable_notice()->set_message("load normal");
        log::Get("server")->info("load normal again");
      }
      if (msg.has_notice()) core_.Broadcast(msg);
    }
    WatchLoad();
  });
}

void Server::Reload(std::shared_ptr<const models::Policy> policy) {
  core_.scheduler->Reload(std::move(policy));
}

bool Server::ReloadTls() {
  if (!core_.Tls()) return false;
  auto next = LoadTls(core_.config);  // throws: the old material keeps serving
  core_.SetTls(next);
  std::vector<std::shared_ptr<ControlConnection>> open;
  {
    std::lock_guard<std::mutex> lock(core_.connections_mutex);
    for (auto& [n, w] : core_.connections)
      if (auto c = w.lock()) open.push_back(std::move(c));
  }
  for (auto& c : open) c->Recheck(next);
  log::Get("server")->info("TLS material reloaded: {} robots allowed{}; {} connections rechecked",
                           next->allow.robot_size(),
                           core_.config.tls().crl_file().empty() ? "" : ", revocation list re-read",
                           open.size());
  return true;
}

void Server::Shutdown() {
  std::lock_guard<std::mutex> lock(shutdown_mutex_);
  if (shut_down_) return;
  shut_down_ = true;
  auto logger = log::Get("server");
  if (started_) logger->info("shutting down: {} sessions", core_.sessions.size());
  const bool drained = !core_.admitting.exchange(false);  // Drain() sent the notice already
  core_.draining.store(true);
  core_.state.store(proto::SERVER_DRAINING);
  // Robots first: notice, goodbye; new connections are no longer accepted
  proto::ControlMessage notice;
  notice.mutable_notice()->set_kind(proto::NOTICE_SHUTTING_DOWN);
  notice.mutable_notice()->set_message("server shutting down");
  if (!drained) core_.Broadcast(notice);
  core_.GoodbyeAll("server shutting down");
  asio::post(io_, [this] {
    std::error_code ec;
    acceptor_.close(ec);
    metrics_acceptor_.close(ec);
    load_timer_.cancel();
    accept_timer_.cancel();
  });
  // In-flight rows are answered, queued ones get SHUTTING_DOWN (the UDP socket is still open)
  core_.scheduler->Stop();
  // Give the goodbyes up to 1.5 s to drain, then stop the network
  for (int i = 0; i < 150 && started_ && core_.open_connections() > 0; ++i)
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  asio::post(io_, [this] {
    std::error_code ec;
    udp_.close(ec);
  });
  work_.reset();
  io_.stop();
  for (auto& t : threads_) t.join();
  threads_.clear();
  if (started_) logger->info("shut down");
  done_.store(true);
  done_.notify_all();
}

size_t Server::Drain(std::chrono::milliseconds timeout) {
  auto logger = log::Get("server");
  if (core_.admitting.exchange(false) && !core_.draining.load()) {
    core_.state.store(proto::SERVER_DRAINING);
    logger->info("draining: {} sessions told to move, new sessions refused, up to {} ms",
                 core_.sessions.size(), timeout.count());
    proto::ControlMessage notice;
    notice.mutable_notice()->set_kind(proto::NOTICE_SHUTTING_DOWN);
    notice.mutable_notice()->set_message("server draining: move to another server");
    core_.Broadcast(notice);
    const auto end = Clock::now() + timeout;
    // Sessions with a control connection; those served from tokens have none to tell and
    // their robots' sessions live elsewhere: they are answered until the shutdown.
    auto with_connection = [this] {
      size_t n = 0;
      for (const auto& s : core_.sessions.All()) n += s->from_token ? 0 : 1;
      return n;
    };
    while (Clock::now() < end && with_connection() > 0)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  size_t left = 0;
  for (const auto& s : core_.sessions.All()) left += s->from_token ? 0 : 1;
  if (left > 0) logger->warn("drain: {} sessions still open after {} ms, saying goodbye", left,
                             timeout.count());
  Shutdown();
  return left;
}

bool Server::Live(std::string* why) const {
  const int64_t beat = core_.scheduler->last_beat_us();
  const int64_t now = std::chrono::duration_cast<std::chrono::microseconds>(
                          Clock::now().time_since_epoch()).count();
  if (beat == 0) {
    *why = "scheduler thread not running";
    return false;
  }
  // The beat comes at least every 100 ms idle, or after each batched pass (a few ms)
  if (now - beat > 5'000'000) {
    *why = "scheduler thread stuck: no beat for " + std::to_string((now - beat) / 1000) + " ms";
    return false;
  }
  return true;
}

bool Server::Ready(std::string* why) const {
  if (!core_.scheduler->policy()) {
    *why = "no model loaded";
    return false;
  }
  if (!core_.admitting.load() || core_.draining.load()) {
    *why = "draining: not admitting sessions";
    return false;
  }
  return Live(why);
}

void Server::Wait() { done_.wait(false); }

}  // namespace morphd::server
