#include "server/control.h"

#include <openssl/ssl.h>
#include <openssl/x509.h>

#include <asio/post.hpp>
#include <asio/write.hpp>
#include <sodium.h>
#include <spdlog/fmt/fmt.h>

#include <chrono>
#include <cmath>

#include "proto/logging.h"
#include "proto/robot.h"

namespace morphd::server {
namespace {

uint64_t NowUs() {
  return static_cast<uint64_t>(std::chrono::duration_cast<std::chrono::microseconds>(
                                   Clock::now().time_since_epoch())
                                   .count());
}

// Constant-time comparison of two credentials of any lengths (compares their hashes).
bool SameCredential(const std::string& a, const std::string& b) {
  unsigned char ha[32], hb[32];
  crypto_generichash(ha, sizeof ha, reinterpret_cast<const unsigned char*>(a.data()), a.size(),
                     nullptr, 0);
  crypto_generichash(hb, sizeof hb, reinterpret_cast<const unsigned char*>(b.data()), b.size(),
                     nullptr, 0);
  return sodium_memcmp(ha, hb, sizeof ha) == 0;
}

const char* RefusalName(proto::RefusalCode c) {
  static thread_local std::string s;
  s = proto::RefusalCode_Name(c);
  return s.c_str();
}

}  // namespace

ControlConnection::ControlConnection(asio::ip::tcp::socket socket, ServerCore* core,
                                     uint64_t number, std::string address,
                                     std::shared_ptr<const ServerTls> tls)
    : tls_(std::move(tls)),
      stream_(std::move(socket), tls_ ? *tls_->asio : *core->plain_context),
      timer_(stream_.get_executor()),
      core_(core),
      number_(number),
      address_(std::move(address)) {
  auto& s = stream_.next_layer();
  std::error_code ec;
  const auto ep = s.remote_endpoint(ec);
  peer_ = ec ? std::string("?") : ep.address().to_string() + ":" + std::to_string(ep.port());
  s.set_option(asio::ip::tcp::no_delay(true), ec);
  s.set_option(asio::socket_base::keep_alive(true), ec);
}

ControlConnection::~ControlConnection() {
  LeavePending();
  if (peer_cert_) X509_free(peer_cert_);
}

void ControlConnection::LeavePending() {
  if (!pending_) return;
  pending_ = false;
  core_->RemovePending(address_);
}

void ControlConnection::Start() {
  {
    std::lock_guard<std::mutex> lock(core_->connections_mutex);
    core_->connections[number_] = weak_from_this();
  }
  asio::post(stream_.get_executor(), [self = shared_from_this()] {
    self->ArmTimer(self->core_->config.hello_timeout_ms());  // covers the TLS handshake too
    if (!self->tls_) {
      self->Read();
      return;
    }
    self->stream_.async_handshake(asio::ssl::stream_base::server,
                                  [self](const std::error_code& ec) { self->OnHandshake(ec); });
  });
}

void ControlConnection::OnHandshake(const std::error_code& ec) {
  if (state_ == State::kClosed) return;
  if (ec) {
    core_->metrics.tls_failures.fetch_add(1, std::memory_order_relaxed);
    std::string why = ec.message();
    const long v = SSL_get_verify_result(stream_.native_handle());
    if (v != X509_V_OK) why = std::string("robot certificate refused: ") + X509_verify_cert_error_string(v);
    std::string suppressed;
    bool log_it = false;
    {
      std::lock_guard<std::mutex> lock(core_->tls_log_mutex);
      const auto now = Clock::now();
      if (core_->tls_log_window == Clock::time_point{} ||
          now - core_->tls_log_window >= std::chrono::seconds(10)) {
        log_it = true;
        core_->tls_log_window = now;
        if (core_->tls_log_suppressed)
          suppressed = " (and " + std::to_string(core_->tls_log_suppressed) + " more in the last 10 s)";
        core_->tls_log_suppressed = 0;
      } else {
        ++core_->tls_log_suppressed;
      }
    }
    if (log_it) log::Get("server")->warn("TLS handshake with {} failed: {}{}", peer_, why, suppressed);
    CloseNow("TLS handshake failed: " + why);
    return;
  }
  peer_cert_ = SSL_get1_peer_certificate(stream_.native_handle());
  identity_ = tls::CommonName(peer_cert_);
  Read();
}

void ControlConnection::Recheck(std::shared_ptr<const ServerTls> now) {
  asio::post(stream_.get_executor(), [self = shared_from_this(), now] {
    if (self->state_ != State::kSession || !self->tls_ || !now) return;
    std::string why;
    if (now->context->Revoked(self->peer_cert_))
      why = "certificate of '" + self->identity_ + "' revoked";
    else
      why = now->Check(self->identity_, self->session_->robot_name, self->session_->profile);
    if (why.empty()) return;
    log::Get("server")->info("{} session ended after reload: {}", log::SessionTag(self->session_->id), why);
    proto::ControlMessage bye;
    bye.mutable_goodbye()->set_reason(why);
    self->Queue(bye);
    self->state_ = State::kClosing;
    self->ArmTimer(1000);
  });
}

void ControlConnection::Send(const proto::ControlMessage& m) {
  asio::post(stream_.get_executor(), [self = shared_from_this(), m] {
    if (self->state_ == State::kSession) self->Queue(m);
  });
}

void ControlConnection::SendAndClose(const proto::ControlMessage& m, proto::RefusalCode refusal) {
  asio::post(stream_.get_executor(), [self = shared_from_this(), m, refusal] {
    if (self->state_ == State::kClosed || self->state_ == State::kClosing) return;
    if (self->state_ == State::kAwaitHello) {
      self->Refuse(refusal, m.has_goodbye() ? m.goodbye().reason() : "closing");
      return;
    }
    self->Queue(m);
    self->state_ = State::kClosing;
    self->ArmTimer(1000);  // a peer that does not read its goodbye is cut off
  });
}

void ControlConnection::Read() {
  auto done = [self = shared_from_this()](const std::error_code& ec, size_t n) {
    self->OnRead(ec, n);
  };
  if (tls_)
    stream_.async_read_some(asio::buffer(read_buf_), std::move(done));
  else
    stream_.next_layer().async_read_some(asio::buffer(read_buf_), std::move(done));
}

void ControlConnection::OnRead(const std::error_code& ec, size_t n) {
  if (state_ == State::kClosed) return;
  if (ec) {
    CloseNow(ec == asio::error::eof ? "peer closed the connection" : "read error: " + ec.message());
    return;
  }
  reader_.Append(std::string_view(read_buf_.data(), n));
  std::string frame;
  while (state_ == State::kAwaitHello || state_ == State::kSession) {
    const auto r = reader_.Next(&frame);
    if (r == wire::FrameReader::Result::kNeedMore) break;
    if (r == wire::FrameReader::Result::kOversized) {
      Refuse(proto::REFUSAL_MALFORMED, "frame longer than 65536 bytes");
      break;
    }
    OnFrame(frame);
  }
  if (state_ == State::kAwaitHello || state_ == State::kSession) Read();
}

void ControlConnection::OnFrame(const std::string& frame) {
  proto::ControlMessage m;
  if (!m.ParseFromString(frame)) {
    Refuse(proto::REFUSAL_MALFORMED, "frame does not parse as a ControlMessage");
    return;
  }
  if (state_ == State::kAwaitHello) {
    if (m.body_case() != proto::ControlMessage::kHello) {
      Refuse(proto::REFUSAL_MALFORMED, "the first frame must be a Hello");
      return;
    }
    OnHello(m.hello());
    return;
  }
  // In session: any frame keeps it alive
  ArmTimer(core_->config.session_timeout_ms());
  proto::ControlMessage out;
  switch (m.body_case()) {
    case proto::ControlMessage::kHeartbeat: {
      auto* ack = out.mutable_heartbeat_ack();
      ack->set_client_time_us(m.heartbeat().client_time_us());
      ack->set_server_time_us(NowUs());
      *ack->mutable_counters() = session_->Counters();
      Queue(out);
      break;
    }
    case proto::ControlMessage::kHealthRequest: {
      auto* h = out.mutable_health();
      h->set_state(core_->state.load());
      h->set_model_identity(core_->scheduler->policy()->identity());
      h->set_sessions(static_cast<uint32_t>(core_->sessions.size()));
      h->set_in_flight(static_cast<uint32_t>(core_->scheduler->in_flight()));
      h->set_queued(static_cast<uint32_t>(core_->scheduler->queued()));
      h->set_max_batch(static_cast<uint32_t>(core_->scheduler->max_batch()));
      *h->mutable_counters() = session_->Counters();
      Queue(out);
      break;
    }
    case proto::ControlMessage::kGoodbye:
      CloseNow("goodbye from the robot: " + m.goodbye().reason());
      break;
    case proto::ControlMessage::kHello:
      Refuse(proto::REFUSAL_MALFORMED, "a session is already open on this connection");
      break;
    default:
      Refuse(proto::REFUSAL_MALFORMED,
             "unexpected frame from a robot (body field " + std::to_string(m.body_case()) + ")");
      break;
  }
}

void ControlConnection::OnHello(const proto::Hello& h) {
  const auto& cfg = core_->config;
  // Checks in the order a client can act on them
  if (h.protocol_version() != wire::kProtocolVersion) {
    Refuse(proto::REFUSAL_UNSUPPORTED_VERSION,
           "protocol_version " + std::to_string(h.protocol_version()) + " not supported (server " +
               std::to_string(wire::kProtocolVersion) + ")");
    return;
  }
  if (!cfg.credential().empty() && !SameCredential(h.credential(), cfg.credential())) {
    Refuse(proto::REFUSAL_BAD_CREDENTIAL, "credential refused");
    return;
  }
  if (tls_) {
    if (auto why = tls_->Check(identity_, h.robot_name(), h.profile()); !why.empty()) {
      Refuse(proto::REFUSAL_BAD_CREDENTIAL, why);
      return;
    }
  }
  if (core_->draining.load() || !core_->admitting.load()) {
    Refuse(proto::REFUSAL_SHUTTING_DOWN, "server is draining: connect to another server");
    return;
  }
  const auto policy = core_->scheduler->policy();
  const int model_layout = policy->meta().architecture().layout_version();
  if (h.layout_version() != static_cast<uint32_t>(obs::kLayoutVersion) ||
      model_layout != obs::kLayoutVersion) {
    Refuse(proto::REFUSAL_LAYOUT_MISMATCH,
           "observation layout " + std::to_string(h.layout_version()) + " but the model uses " +
               std::to_string(model_layout));
    return;
  }
  if (!h.has_profile()) {
    Refuse(proto::REFUSAL_INVALID_PROFILE, "profile is missing");
    return;
  }
  if (auto e = ValidateRobotProfile(h.profile()); !e.empty()) {
    Refuse(proto::REFUSAL_INVALID_PROFILE, e);
    return;
  }
  const double deadline = cfg.scheduler().deadline_ms();
  const double asked = h.requested_deadline_ms();
  if (!(asked == 0 || (std::isfinite(asked) && asked >= cfg.min_deadline_ms()))) {
    Refuse(proto::REFUSAL_MALFORMED,
           fmt::format("requested_deadline_ms {} is outside the range [{}, {}] ms (0 = the "
                       "server's {} ms; more is granted as {})",
                       asked, cfg.min_deadline_ms(), deadline, deadline, deadline));
    return;
  }
  auto s = std::make_shared<Session>();
  s->id = wire::RandomSessionId();
  s->key = wire::RandomKey();
  s->profile = h.profile();
  s->profile_vector = ProfileVector(h.profile());
  s->client_name = h.client_name().substr(0, 128);
  s->robot_name = h.robot_name().substr(0, 64);
  s->deadline_ms = asked > 0 ? std::min(asked, deadline) : deadline;
  s->own_deadline = s->deadline_ms < deadline;
  s->shard_lease = core_->scheduler->AssignShard();
  std::string token;
  if (core_->fleet_secret) {  // the key derived from the token, so that any replica has it
    TokenClaims c;
    c.session_id = s->id;
    c.expires_unix_s = UnixSeconds() + static_cast<uint64_t>(cfg.session_token_ttl_s());
    c.deadline_ms = s->deadline_ms;
    c.own_deadline = s->own_deadline;
    c.profile = s->profile;
    c.model_identity = policy->identity();
    c.robot_name = s->robot_name;
    token = core_->fleet_secret->Issue(c, &s->key);
    s->model_identity = c.model_identity;
  }
  if (!core_->sessions.Add(s, static_cast<size_t>(cfg.max_sessions()))) {
    Refuse(proto::REFUSAL_SERVER_FULL,
           "server full (" + std::to_string(cfg.max_sessions()) + " sessions)");
    return;
  }
  session_ = s;
  state_ = State::kSession;
  LeavePending();
  core_->metrics.sessions.fetch_add(1);
  const auto opts = core_->scheduler->options();
  proto::ControlMessage out;
  auto* info = out.mutable_session();
  info->set_session_id(s->id);
  info->set_session_key(std::string(reinterpret_cast<const char*>(s->key.data()), s->key.size()));
  info->set_model_identity(policy->identity());
  info->set_layout_version(static_cast<uint32_t>(model_layout));
  info->set_control_period_ms(cfg.control_period_ms());
  info->set_deadline_ms(s->deadline_ms);
  info->set_udp_port(core_->udp_port);
  info->set_protocol_version(wire::kProtocolVersion);
  info->set_diffusion_steps(static_cast<uint32_t>(opts.steps));
  info->set_sampler(models::SamplerName(opts.kind));
  info->set_heartbeat_interval_ms(static_cast<uint32_t>(cfg.heartbeat_interval_ms()));
  info->set_session_timeout_ms(static_cast<uint32_t>(cfg.session_timeout_ms()));
  info->set_server_time_us(NowUs());
  if (!token.empty()) info->set_session_token(token);
  Queue(out);
  ArmTimer(cfg.session_timeout_ms());
  log::Get("server")->info("{} session opened ({} '{}', {}, {}, deadline {} ms)",
                           log::SessionTag(s->id), s->robot_name.empty() ? "robot" : s->robot_name,
                           s->client_name, peer_,
                           tls_ ? "TLS identity '" + identity_ + "'" : std::string("plaintext"),
                           s->deadline_ms);
}

void ControlConnection::Refuse(proto::RefusalCode code, const std::string& message) {
  core_->metrics.refusals.fetch_add(1, std::memory_order_relaxed);
  log::Get("server")->info("{}refused {}: {} ({})",
                           session_ ? log::SessionTag(session_->id) + " " : std::string(),
                           RefusalName(code), message, peer_);
  proto::ControlMessage out;
  out.mutable_refusal()->set_code(code);
  out.mutable_refusal()->set_message(message);
  Queue(out);
  state_ = State::kClosing;
  ArmTimer(1000);
}

void ControlConnection::Queue(const proto::ControlMessage& m) {
  if (out_.size() >= 64) {  // the peer does not read: cut it off
    CloseNow("peer does not read its frames (64 queued)");
    return;
  }
  std::string frame;
  wire::AppendFrame(m, &frame);
  out_.push_back(std::move(frame));
  if (!writing_) Write();
}

void ControlConnection::Write() {
  writing_ = true;
  auto done = [self = shared_from_this()](const std::error_code& ec, size_t) {
                      self->writing_ = false;
                      if (self->state_ == State::kClosed) return;
                      if (ec) {
                        self->CloseNow("write error: " + ec.message());
                        return;
                      }
                      self->out_.pop_front();
                      if (!self->out_.empty()) {
                        self->Write();
                      } else if (self->state_ == State::kClosing) {
                        self->CloseNow("closed after final frame");
                      }
  };
  if (tls_)
    asio::async_write(stream_, asio::buffer(out_.front()), std::move(done));
  else
    asio::async_write(stream_.next_layer(), asio::buffer(out_.front()), std::move(done));
}

void ControlConnection::ArmTimer(int ms) {
  timer_.expires_after(std::chrono::milliseconds(ms));
  timer_.async_wait([self = shared_from_this(), expiry = timer_.expiry()](const std::error_code& ec) {
    if (ec || self->state_ == State::kClosed || self->timer_.expiry() != expiry) return;
    switch (self->state_) {
      case State::kAwaitHello:
        self->Refuse(proto::REFUSAL_TIMEOUT, "no Hello within " +
                                                 std::to_string(self->core_->config.hello_timeout_ms()) +
                                                 " ms");
        break;
      case State::kSession: {
        proto::ControlMessage bye;
        bye.mutable_goodbye()->set_reason("session timeout: no frame for " +
                                          std::to_string(self->core_->config.session_timeout_ms()) +
                                          " ms");
        log::Get("server")->info("{} session timed out ({})", log::SessionTag(self->session_->id),
                                 self->peer_);
        self->Queue(bye);
        self->state_ = State::kClosing;
        self->ArmTimer(1000);
        break;
      }
      default:
        self->CloseNow("peer did not take its final frame");
    }
  });
}

void ControlConnection::CloseNow(const std::string& why) {
  if (state_ == State::kClosed) return;
  state_ = State::kClosed;
  LeavePending();
  if (session_) {
    core_->sessions.Remove(session_->id);
    core_->metrics.sessions.fetch_sub(1);
    log::Get("server")->info("{} session closed: {}", log::SessionTag(session_->id), why);
  }
  std::error_code ec;
  stream_.next_layer().shutdown(asio::ip::tcp::socket::shutdown_both, ec);
  stream_.next_layer().close(ec);
  timer_.cancel();
  std::lock_guard<std::mutex> lock(core_->connections_mutex);
  core_->connections.erase(number_);
}

}  // namespace morphd::server
