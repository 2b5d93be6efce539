// The state the server's parts share: configuration, sessions, metrics, the scheduler and the
// registry of control connections (for notices). Owned by Server; everything in here outlives
// the network threads. Thread-safety: each member documents its own; `state` is atomic.
#pragma once

#include <asio/ssl/context.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "proto/config.pb.h"
#include "proto/server.pb.h"
#include "proto/tls.h"
#include "proto/wire.pb.h"
#include "server/metrics.h"
#include "server/scheduler.h"
#include "server/session.h"
#include "server/session_token.h"

namespace morphd::server {

class ControlConnection;

// The control plane's TLS material: built whole from the config's files (LoadTls) and replaced
// whole on reload; connections keep the one they were accepted with. Immutable once built.
struct ServerTls {
  std::shared_ptr<tls::Context> context;      // certificate, key, fleet CA, CRL
  std::shared_ptr<asio::ssl::context> asio;   // the same SSL_CTX for asio::ssl
  proto::AllowList allow;
  // "" when `identity` (a robot certificate's common name) may open a session claiming
  // `robot_name` with `profile`; else why not.
  std::string Check(const std::string& identity, const std::string& robot_name,
                    const proto::RobotProfile& profile) const;
};
// Reads tls.* and allow_list of `c`. Throws ConfigError naming the file that is wrong.
std::shared_ptr<const ServerTls> LoadTls(const proto::ServeConfig& c);

struct ServerCore {
  proto::ServeConfig config;
  Metrics metrics;
  SessionTable sessions;
  std::unique_ptr<Scheduler> scheduler;
  uint16_t udp_port = 0;  // bound data-plane port, announced in SessionInfo
  // ServeConfig.fleet_secret_file, loaded; null without one. Immutable after construction.
  std::unique_ptr<const FleetSecret> fleet_secret;
  std::atomic<proto::ServerState> state{proto::SERVER_SERVING};
  std::atomic<bool> draining{false};   // shutting down: data plane answers SHUTTING_DOWN
  std::atomic<bool> admitting{true};   // false from Drain() on: Hellos are refused

  // TLS: null when the control plane is plaintext (loopback or insecure_no_tls). Take a copy
  // with Tls(); Server::ReloadTls swaps it.
  std::shared_ptr<const ServerTls> Tls();
  void SetTls(std::shared_ptr<const ServerTls> t);
  // The context plaintext connections' (unused) TLS layer is built on.
  std::shared_ptr<asio::ssl::context> plain_context;
  std::mutex tls_mutex;
  std::shared_ptr<const ServerTls> tls;
  // Rate limit for per-connection TLS failure lines (a flood of bad handshakes is one line per 10 s).
  std::mutex tls_log_mutex;
  Clock::time_point tls_log_window{};
  uint64_t tls_log_suppressed = 0;

  // Connections without a session yet, by source address (the bound before Hello).
  struct Pending {
    std::mutex mutex;
    std::unordered_map<std::string, int> by_address;
    int total = 0;
  } pending;
  // Takes a place for a connection from `address`; false (and `*why`) when either bound is
  // reached. Thread-safe.
  bool AddPending(const std::string& address, std::string* why);
  void RemovePending(const std::string& address);  // thread-safe

  // Control connections by connection number, for Notice broadcasts.
  std::mutex connections_mutex;
  std::unordered_map<uint64_t, std::weak_ptr<ControlConnection>> connections;
  std::atomic<uint64_t> next_connection{1};

  // Sends `m` on every control connection with an open session (thread-safe).
  void Broadcast(const proto::ControlMessage& m);
  // Closes every control connection after a Goodbye (thread-safe).
  void GoodbyeAll(const std::string& reason);
  size_t open_connections();
};

}  // namespace morphd::server
