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

namespace morphd::server {

struct Intake {
  enum class Kind { kRequest, kDrop, kInvalid };
  Kind kind = Kind::kDrop;
  DropReason drop = DropReason::kMalformed;  // kDrop
  std::string detail;                        // kInvalid: what was wrong
};

// Fills `req` (everything but reply_to) on kRequest; on kInvalid sets req->session and
// req->sequence so the caller can answer. Counts nothing itself.
Intake TakeDatagram(std::span<const uint8_t> datagram, const SessionTable& sessions,
                    Clock::time_point received, proto::Observation* scratch, Request* req);

// The answer without targets the data plane sends itself (INVALID_OBSERVATION with the
// intake's detail, SHUTTING_DOWN while draining, SHED on a full queue): the request's
// sequence and client send time echoed, `detail` when not empty.
proto::Action ErrorAnswer(const Request& req, proto::ActionStatus status, const std::string& detail);

}  // namespace morphd::server
