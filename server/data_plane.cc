#include "server/data_plane.h"

#include <cmath>

#include "proto/robot.h"
#include "proto/wire.h"

namespace morphd::server {
namespace {

Intake Drop(DropReason r) {
  Intake i;
  i.kind = Intake::Kind::kDrop;
  i.drop = r;
  return i;
}

Intake Invalid(std::string detail) {
  Intake i;
  i.kind = Intake::Kind::kInvalid;
  i.detail = std::move(detail);
  return i;
}

Intake Refused(std::string detail) {
  Intake i;
  i.kind = Intake::Kind::kRefused;
  i.detail = std::move(detail);
  return i;
}

int64_t SteadyMs(Clock::time_point t) {
  return std::chrono::duration_cast<std::chrono::milliseconds>(t.time_since_epoch()).count();
}

// A session this replica does not know, from the token in its observation (see data_plane.h).
// Returns the new session (added to the table) or why not.
std::shared_ptr<Session> FromToken(std::span<const uint8_t> d, uint64_t id, const TokenIntake& t,
                                   proto::Observation* obs, Request* req, Intake* why) {
  obs->Clear();
  const auto raw = d.subspan(wire::kHeaderSize, d.size() - wire::kHeaderSize - wire::kTagSize);
  if (!obs->ParseFromArray(raw.data(), static_cast<int>(raw.size())) || !obs->has_session_token()) {
    *why = Drop(DropReason::kUnknownSession);
    return nullptr;
  }
  TokenClaims c;
  wire::SessionKey key{};
  const auto check = t.secret->Verify(obs->session_token(), t.now_unix_s, &c, &key);
  if (check == FleetSecret::Check::kBadTag || check == FleetSecret::Check::kMalformed ||
      c.session_id != id) {
    *why = Drop(DropReason::kBadToken);
    return nullptr;
  }
  std::string_view payload;
  if (wire::OpenDatagram(d, key, &payload) != wire::DatagramError::kNone) {
    *why = Drop(DropReason::kBadMac);
    return nullptr;
  }
  // Authenticated: a robot holding a session the fleet issued.
  auto s = std::make_shared<Session>();
  s->id = c.session_id;
  s->key = key;
  s->profile = c.profile;
  s->profile_vector = ProfileVector(c.profile);
  s->robot_name = c.robot_name;
  s->client_name = "token of " + (c.robot_name.empty() ? std::string("robot") : c.robot_name);
  s->deadline_ms = c.deadline_ms;
  s->own_deadline = c.own_deadline;
  s->from_token = true;
  s->shard_lease = t.scheduler->AssignShard();
  s->expires_unix_s = c.expires_unix_s;
  s->model_identity = c.model_identity;
  req->session = s;
  req->sequence = obs->sequence();
  req->client_send_time_us = obs->client_send_time_us();
  if (check == FleetSecret::Check::kExpired) {
    *why = Refused("session token expired " + std::to_string(t.now_unix_s - c.expires_unix_s) +
                   " s ago: open a new session (Hello)");
    return nullptr;
  }
  const std::string here = t.scheduler->policy()->identity();
  if (c.model_identity != here) {
    *why = Refused("session opened on model '" + c.model_identity + "' but this replica serves '" +
                   here + "': open a new session (Hello) to use it");
    return nullptr;
  }
  if (!ValidateRobotProfile(c.profile).empty() || !(c.deadline_ms > 0)) {
    *why = Refused("session token carries an invalid profile or deadline");
    return nullptr;
  }
  if (!t.sessions->Add(s, t.max_sessions)) {
    // Another datagram of the same session may have added it first: use that one.
    if (auto existing = t.sessions->Find(id)) return existing;
    *why = Refused("replica full (" + std::to_string(t.max_sessions) + " sessions): open a session elsewhere");
    return nullptr;
  }
  return s;
}

template <typename R>
std::string CheckField(const char* name, const R& field, int want) {
  if (field.size() != want)
    return std::string(name) + " has " + std::to_string(field.size()) + " values, expected " +
           std::to_string(want);
  for (int i = 0; i < field.size(); ++i)
    if (!std::isfinite(field.Get(i)))
      return std::string(name) + "[" + std::to_string(i) + "] is not finite";
  return "";
}

}  // namespace

Intake TakeDatagram(std::span<const uint8_t> d, const SessionTable& sessions,
                    Clock::time_point received, proto::Observation* obs, Request* req,
                    const TokenIntake* tokens) {
  // Envelope
  wire::DatagramHeader h;
  if (auto e = wire::PeekDatagram(d, wire::DatagramKind::kObservation, &h);
      e != wire::DatagramError::kNone)
    return Drop(FromDatagramError(e));
  auto session = sessions.Find(h.session_id);
  bool created = false;
  if (!session) {
    if (!tokens || !tokens->secret) return Drop(DropReason::kUnknownSession);
    Intake why;
    session = FromToken(d, h.session_id, *tokens, obs, req, &why);
    if (!session) return why;
    created = true;
  }
  if (session->from_token) session->last_seen_ms.store(SteadyMs(received), std::memory_order_relaxed);
  std::string_view payload;
  if (wire::OpenDatagram(d, session->key, &payload) != wire::DatagramError::kNone) {
    session->dropped.fetch_add(1, std::memory_order_relaxed);
    return Drop(DropReason::kBadMac);
  }
  // Authenticated from here on
  obs->Clear();
  if (!obs->ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
    session->dropped.fetch_add(1, std::memory_order_relaxed);
    return Drop(DropReason::kMalformed);
  }
  req->session = session;
  req->sequence = obs->sequence();
  req->client_send_time_us = obs->client_send_time_us();
  switch (session->CheckSequence(obs->sequence())) {
    case SequenceCheck::kAccept: break;
    case SequenceCheck::kMissing:
      session->invalid.fetch_add(1, std::memory_order_relaxed);
      return Invalid("sequence is missing or zero");
    case SequenceCheck::kReplay:
      session->dropped.fetch_add(1, std::memory_order_relaxed);
      return Drop(DropReason::kReplay);
    case SequenceCheck::kStale:
      session->dropped.fetch_add(1, std::memory_order_relaxed);
      return Drop(DropReason::kStale);
  }
  session->observations.fetch_add(1, std::memory_order_relaxed);
  // Content
  std::string e = CheckField("history", obs->history(), obs::kHistoryDim);
  if (e.empty()) e = CheckField("command", obs->command(), obs::kCommandDim);
  if (e.empty()) e = CheckField("gait", obs->gait(), obs::kGaitDim);
  if (!e.empty()) {
    session->invalid.fetch_add(1, std::memory_order_relaxed);
    return Invalid(e);
  }
  std::copy(obs->history().begin(), obs->history().end(), req->input.history.begin());
  std::copy(obs->command().begin(), obs->command().end(), req->input.command.begin());
  std::copy(obs->gait().begin(), obs->gait().end(), req->input.gait.begin());
  req->input.profile = session->profile_vector;
  req->received = received;
  req->deadline = received + std::chrono::microseconds(
                                 static_cast<int64_t>(session->deadline_ms * 1000.0));
  Intake ok;
  ok.kind = Intake::Kind::kRequest;
  ok.from_token = created;
  return ok;
}

proto::Action ErrorAnswer(const Request& req, proto::ActionStatus status, const std::string& detail) {
  proto::Action a;
  a.set_sequence(req.sequence);
  a.set_status(status);
  a.set_client_send_time_us(req.client_send_time_us);
  if (!detail.empty()) a.set_detail(detail);
  return a;
}

}  // namespace morphd::server
