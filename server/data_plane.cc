#include "server/data_plane.h"

#include <cmath>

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
                    Clock::time_point received, proto::Observation* obs, Request* req) {
  // Envelope
  wire::DatagramHeader h;
  if (auto e = wire::PeekDatagram(d, wire::DatagramKind::kObservation, &h);
      e != wire::DatagramError::kNone)
    return Drop(FromDatagramError(e));
  auto session = sessions.Find(h.session_id);
  if (!session) return Drop(DropReason::kUnknownSession);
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
