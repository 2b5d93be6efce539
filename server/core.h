// The state the server's parts share: configuration, sessions, metrics, the scheduler and the
// registry of control connections (for notices). Owned by Server; everything in here outlives
// the network threads. Thread-safety: each member documents its own; `state` is atomic.
#pragma once

#include <atomic>
#include <cstdint>
#include <functional>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "proto/server.pb.h"
#include "proto/wire.pb.h"
#include "server/metrics.h"
#include "server/scheduler.h"
#include "server/session.h"

namespace morphd::server {

class ControlConnection;

struct ServerCore {
  proto::ServeConfig config;
  Metrics metrics;
  SessionTable sessions;
  std::unique_ptr<Scheduler> scheduler;
  uint16_t udp_port = 0;  // bound data-plane port, announced in SessionInfo
  std::atomic<proto::ServerState> state{proto::SERVER_SERVING};
  std::atomic<bool> draining{false};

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
