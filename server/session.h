// Sessions: one per connected robot, created by the control plane (TCP Hello), looked up by
// the data plane (UDP) for every datagram. A session is small state: id, key, profile,
// the replay window and counters. The history is not kept here: it travels in every packet.
//
// Thread-safety: SessionTable is safe from any thread (shared mutex; lookups take the shared
// side). Session fields are immutable after creation except the replay window (its own mutex)
// and the counters (relaxed atomics).
#pragma once

#include <array>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <shared_mutex>
#include <string>
#include <unordered_map>
#include <vector>

#include "proto/observation.h"
#include "proto/robot.pb.h"
#include "proto/wire.h"
#include "proto/wire.pb.h"

namespace morphd::server {

enum class SequenceCheck { kAccept, kReplay, kStale, kMissing };

// Sliding replay window over sequence numbers: accepts a number once, only if it is newer
// than every number accepted before (older ones were overtaken; their answers are useless).
// Distinguishes a duplicate of one of the last 64 accepted numbers (replay) from an older,
// never-seen one (stale). Not thread-safe by itself (Session guards it).
class ReplayWindow {
 public:
  SequenceCheck Check(uint64_t sequence);
  uint64_t highest() const { return highest_; }

 private:
  uint64_t highest_ = 0;
  uint64_t seen_ = 0;  // bit i: highest_ - i was accepted
};

// A session's place on a scheduler shard (Scheduler::AssignShard): while it lives, its shard
// counts one more session, so that a new session goes to the shard with the fewest. Held by
// the Session, so the count drops when the last reference to the session is gone (its table
// entry and the requests of it still in flight), whichever way it ended.
class ShardLease {
 public:
  using Counts = std::vector<std::atomic<int>>;
  ShardLease(std::shared_ptr<Counts> counts, int shard);
  ~ShardLease();
  ShardLease(const ShardLease&) = delete;
  ShardLease& operator=(const ShardLease&) = delete;
  int shard() const { return shard_; }

 private:
  std::shared_ptr<Counts> counts_;  // shared with the scheduler, which may go first
  int shard_;
};

struct Session {
  uint64_t id = 0;
  wire::SessionKey key{};
  proto::RobotProfile profile;
  std::array<float, obs::kProfileDim> profile_vector{};  // Table I order (proto/robot.h)
  std::string client_name;
  std::string robot_name;
  double deadline_ms = 0;  // granted
  // Its place on a scheduler shard (Scheduler::AssignShard), counted there while it lives.
  std::shared_ptr<const ShardLease> shard_lease;
  int shard() const { return shard_lease ? shard_lease->shard() : 0; }  // where its requests go
  // True when the robot asked for less than the server's deadline: its misses are its own
  // and never move the server state that every robot is told (Server::WatchLoad).
  bool own_deadline = false;
  // Made by this replica from a session token another replica issued (no control connection):
  // ended when idle for session_timeout_ms or at the token's expiry (Server::WatchLoad).
  bool from_token = false;
  uint64_t expires_unix_s = 0;
  std::string model_identity;  // from the token: the model the session was opened on
  std::atomic<int64_t> last_seen_ms{0};  // steady clock, of the last datagram (token sessions)

  // Replay window, under its mutex (UDP threads).
  SequenceCheck CheckSequence(uint64_t sequence) {
    std::lock_guard<std::mutex> lock(window_mutex_);
    return window_.Check(sequence);
  }

  std::atomic<uint64_t> observations{0}, actions{0}, degraded{0}, shed{0}, invalid{0},
      dropped{0};
  std::atomic<uint64_t> queue_full{0};  // of `shed`: refused because the request queue was full
  // What the load watch saw last (touched only by Server::WatchLoad, one timer at a time).
  uint64_t watched_shed = 0, watched_degraded = 0, watched_queue_full = 0;
  proto::SessionCounters Counters() const;

 private:
  std::mutex window_mutex_;
  ReplayWindow window_;
};

class SessionTable {
 public:
  // Adds `s`; false when max_sessions are open already (the caller refuses SERVER_FULL).
  bool Add(std::shared_ptr<Session> s, size_t max_sessions);
  void Remove(uint64_t id);
  std::shared_ptr<Session> Find(uint64_t id) const;
  size_t size() const;
  std::vector<std::shared_ptr<Session>> All() const;

 private:
  mutable std::shared_mutex mutex_;
  std::unordered_map<uint64_t, std::shared_ptr<Session>> sessions_;
};

}  // namespace morphd::server
