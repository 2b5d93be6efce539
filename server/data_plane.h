// The data plane's pure part: turning one received datagram into a scheduler Request, or into
// a counted drop, or into a typed error reply. No I/O here (server.cc does the sockets), so the
// checks are testable one by one.
//
// Then, for what it refuses itself, the answer (ErrorAnswer).
//
// Order of checks: envelope (length, magic, version, kind) -> session lookup -> MAC -> payload
// parse -> sequence (missing / replay / stale) -> content (dimensions, finiteness).
// Everything before the MAC check is dropped unanswered (the sender is not authenticated);
// authenticated bad content is answered ACTION_INVALID_OBSERVATION.
#pragma once

#include <cstdint>
#include <memory>
#include <span>
#include <string>

#include "proto/wire.pb.h"
#include "server/metrics.h"
#include "server/scheduler.h"
#include "server/session.h"
#include "server/session_token.h"

namespace morphd::server {

struct Intake {
  // kRefused: an authentic session token this replica will not serve (answered
  // ACTION_SESSION_REFUSED with `detail`).
  enum class Kind { kRequest, kDrop, kInvalid, kRefused };
  Kind kind = Kind::kDrop;
  DropReason drop = DropReason::kMalformed;  // kDrop
  std::string detail;                        // kInvalid / kRefused: what was wrong
  bool from_token = false;                   // the session was made from the token just now
};

// Sessions from tokens (server/session_token.h): a datagram whose session this replica does
// not know is taken if its observation carries a token of the fleet. Order for such a
// datagram: payload parse (before the MAC: the token is in it; bounded by kMaxDatagram) ->
// token tag -> token's session id = the header's -> datagram MAC under the key derived from the
// token -> expiry, model identity, room -> a Session added to `sessions` -> the usual checks.
struct TokenIntake {
  const FleetSecret* secret = nullptr;     // null: unknown sessions are dropped
  SessionTable* sessions = nullptr;        // where a session made from a token goes
  size_t max_sessions = 0;
  const Scheduler* scheduler = nullptr;    // what this replica serves now: its policy()
  uint64_t now_unix_s = 0;
};

// Fills `req` (everything but reply_to) on kRequest; on kInvalid and kRefused sets
// req->session and req->sequence so the caller can answer. Counts nothing itself.
Intake TakeDatagram(std::span<const uint8_t> datagram, const SessionTable& sessions,
                    Clock::time_point received, proto::Observation* scratch, Request* req,
                    const TokenIntake* tokens = nullptr);

// The answer without targets the data plane sends itself (INVALID_OBSERVATION with the
// intake's detail, SESSION_REFUSED with a refused token's, SHUTTING_DOWN while draining, SHED
// on a full queue): the request's
// sequence and client send time echoed, `detail` when not empty.
proto::Action ErrorAnswer(const Request& req, proto::ActionStatus status, const std::string& detail);

}  // namespace morphd::server
