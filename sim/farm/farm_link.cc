#include "sim/farm/farm_link.h"

#include <chrono>
#include <cmath>
#include <thread>

#include "proto/wire.h"

namespace morphd::farm {
namespace {

// The payload of a sealed datagram of `kind`, unverified (the farm's server is the only
// sender; the session verifies every datagram itself). False when it is not one.
bool PayloadOf(std::span<const uint8_t> d, wire::DatagramKind kind, uint64_t* session_id,
               std::span<const uint8_t>* payload) {
  wire::DatagramHeader h;
  if (d.size() > wire::kMaxDatagram || wire::PeekDatagram(d, kind, &h) != wire::DatagramError::kNone)
    return false;
  *session_id = h.session_id;
  *payload = d.subspan(wire::kHeaderSize, d.size() - wire::kHeaderSize - wire::kTagSize);
  return true;
}

}  // namespace

FaultyLink::FaultyLink(clients::DatagramTransport* inner, const proto::FarmFaults& f,
                       bool lockstep, uint64_t seed)
    : inner_(inner), faults_(f), lockstep_(lockstep), rng_(seed) {
  // One exchange is lost with probability `loss`: in real time split over both directions.
  p_dir_ = lockstep ? f.loss() : 1.0 - std::sqrt(1.0 - f.loss());
}

void FaultyLink::BeginTick(double intended_s) {
  tick_time_ = intended_s;
  sent_this_tick_ = false;
}

bool FaultyLink::WillDropNextSend() {
  if (next_drop_ < 0) next_drop_ = (p_dir_ > 0 && U() < p_dir_) ? 1 : 0;
  return next_drop_ == 1;
}

bool FaultyLink::SendTo(const sockaddr_in& to, std::span<const uint8_t> bytes) {
  uint64_t session = 0;
  std::span<const uint8_t> pl;
  if (!PayloadOf(bytes, wire::DatagramKind::kObservation, &session, &pl) ||
      !obs_.ParseFromArray(pl.data(), static_cast<int>(pl.size())))
    return inner_->SendTo(to, bytes);  // not an observation: not the farm's to count
  last_key_ = {session, obs_.sequence()};
  sent_this_tick_ = true;
  Entry& e = pending_[last_key_];
  e = Entry{};
  e.intended_s = tick_time_;
  const bool drop = WillDropNextSend();
  next_drop_ = -1;
  if (drop) {
    e.dropped = true;
    ++dropped_out_;
    return true;  // sent, as far as the sender can tell
  }
  return inner_->SendTo(to, bytes);
}

bool FaultyLink::Judge(std::span<const uint8_t> d, double now, double* delay, bool* current) {
  *delay = 0;
  *current = false;
  uint64_t session = 0;
  std::span<const uint8_t> pl;
  // Only answers of the session the last observation went to (as the session accepts them).
  if (!PayloadOf(d, wire::DatagramKind::kAction, &session, &pl) || session != last_key_.first ||
      !action_.ParseFromArray(pl.data(), static_cast<int>(pl.size())))
    return true;
  const Key key{session, action_.sequence()};
  *current = key == last_key_;
  auto it = pending_.find(key);
  if (it == pending_.end() || it->second.answered) return true;  // not ours to judge
  if (!lockstep_ && p_dir_ > 0 && U() < p_dir_) {
    ++dropped_back_;
    return false;
  }
  double dl = 0;
  if (faults_.delay_ms() > 0 || faults_.jitter_ms() > 0)
    dl = 1e-3 * (faults_.delay_ms() + faults_.jitter_ms() * U());
  *delay = dl;
  it->second.answered = true;
  it->second.answer_s = now + dl;
  it->second.status = action_.status();
  if (it->second.resolved_lost_pending) late_answers_.push_back(it->first);
  return true;
}

long FaultyLink::Receive(std::span<uint8_t> buf, double timeout_s, sockaddr_in* from) {
  const double deadline = clients::MonotonicSeconds() + timeout_s;
  for (;;) {
    const double left = deadline - clients::MonotonicSeconds();
    const long n = inner_->Receive(buf, std::max(0.0, left), from);
    if (n <= 0) return n;
    const double now = clients::MonotonicSeconds();
    double delay = 0;
    bool current = false;
    const auto d = std::span<const uint8_t>(buf.data(), std::min<size_t>(n, buf.size()));
    if (Judge(d, now, &delay, &current)) {
      if (delay <= 0 || !current) return n;
      if (now + delay <= deadline) {
        std::this_thread::sleep_for(std::chrono::duration<double>(delay));
        return n;
      }
      // It arrives after the deadline: never seen in this tick (late).
    }
    // Lost (or too late): keep listening for the rest of the wait.
    if (deadline - clients::MonotonicSeconds() <= 0) return 0;
  }
}

}  // namespace morphd::farm
