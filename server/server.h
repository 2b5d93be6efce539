// The policy server: binds the control plane (TCP), the data plane (UDP) and the metrics
// endpoint (HTTP, Prometheus text), runs the network threads and the scheduler.
//
//   Server s(config, policy);   // binds; throws ConfigError / std::system_error
//   s.Start();                  // network threads + scheduler
//   s.Reload(new_policy);       // hot swap between iterations, sessions stay
//   s.Drain();                  // SIGTERM: refuse Hellos, tell sessions to move, answer their
//                               // observations until they left (drain_timeout_ms), Shutdown()
//   s.Shutdown();               // graceful: notice + goodbye, in-flight rows answered
//
// The metrics port also answers the orchestrator's probes: GET /healthz (200 while the
// scheduler thread stamps its beat; liveness) and GET /readyz (200 while a model is loaded,
// the scheduler runs and the server admits sessions; readiness). Otherwise 503, the body says why.
//
// Network threads only receive, authenticate, validate and hand over (data_plane.h); the one
// scheduler thread owns the batch (scheduler.h). Thread-safety: all public methods may be
// called from any thread; Shutdown() is idempotent and is called by the destructor.
#pragma once

#include <asio/executor_work_guard.hpp>
#include <asio/io_context.hpp>
#include <asio/ip/tcp.hpp>
#include <asio/ip/udp.hpp>
#include <asio/steady_timer.hpp>
#include <array>
#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "models/policy.h"
#include "proto/server.pb.h"
#include "server/core.h"

namespace morphd::server {

class Server : public ReplySink {
 public:
  Server(const proto::ServeConfig& config, std::shared_ptr<const models::Policy> policy);
  ~Server() override;
  Server(const Server&) = delete;
  Server& operator=(const Server&) = delete;

  void Start();
  // Swaps the model between iterations; robots get NOTICE_MODEL_RELOADED once it serves.
  // Throws ConfigError if the scheduler config does not fit the new model.
  void Reload(std::shared_ptr<const models::Policy> policy);
  // Re-reads the TLS files (certificate, key, CA, CRL) and the allow list: new connections use
  // them, open sessions whose certificate is now revoked or not allowed are ended. False when
  // the server is plaintext. Throws ConfigError (the old material keeps serving).
  bool ReloadTls();
  void Shutdown();
  // Stops admitting (Hello -> REFUSAL_SHUTTING_DOWN, /readyz 503), sends every session
  // NOTICE_SHUTTING_DOWN, keeps answering observations until no session is left or `timeout`
  // has passed, then Shutdown(). Returns the sessions that were still open at the end.
  size_t Drain(std::chrono::milliseconds timeout);
  // Probes (the metrics port's /healthz and /readyz): true when fine, else false and `why`.
  bool Live(std::string* why) const;
  bool Ready(std::string* why) const;
  // Blocks until Shutdown() has finished (from another thread or a signal handler).
  void Wait();

  uint16_t tcp_port() const { return tcp_port_; }
  uint16_t udp_port() const { return core_.udp_port; }
  uint16_t metrics_port() const { return metrics_port_; }  // 0 when off
  const Metrics& metrics() const { return core_.metrics; }
  Scheduler& scheduler() { return *core_.scheduler; }
  size_t sessions() const { return core_.sessions.size(); }
  proto::ServerState state() const { return core_.state.load(); }

 private:
  void SendAction(const Session& session, const asio::ip::udp::endpoint& to,
                  const proto::Action& action) override;
  void Accept();
  void Admit(asio::ip::tcp::socket s);
  void OnAcceptError(const std::error_code& ec);
  void AcceptMetrics();
  void Receive();
  void OnDatagram(size_t n);
  void WatchLoad();

  ServerCore core_;  // outlives the io_context below
  asio::io_context io_;
  asio::executor_work_guard<asio::io_context::executor_type> work_;
  asio::ip::tcp::acceptor acceptor_;
  asio::ip::tcp::acceptor metrics_acceptor_;
  asio::ip::udp::socket udp_;
  int udp_fd_ = -1;
  asio::steady_timer load_timer_;
  uint16_t tcp_port_ = 0, metrics_port_ = 0;
  // UDP receive state (one receive outstanding at a time)
  std::array<uint8_t, 4097> rx_buf_;
  asio::ip::udp::endpoint rx_from_;
  proto::Observation rx_obs_;
  Request rx_req_;
  // Load watch (notices on SHEDDING / normal)
  int calm_ticks_ = 0;
  // Accept loop: back-off after resource errors, rate-limited warnings (accept handler only).
  struct LogLimit {  // at most one line per 10 s; the next one says how many were held back
    bool Allow(Clock::time_point now);
    std::string Suppressed();
    Clock::time_point window_start_{};
    uint64_t suppressed_ = 0;
  };
  asio::steady_timer accept_timer_;
  int accept_backoff_ms_ = 0;
  LogLimit accept_log_, refused_log_;
  std::vector<std::thread> threads_;
  std::mutex shutdown_mutex_;
  bool started_ = false, shut_down_ = false;
  std::atomic<bool> done_{false};
};

}  // namespace morphd::server
