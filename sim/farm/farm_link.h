// A farm robot's data plane as the farm sees it: the ClientSession's own UDP socket wrapped
// (ClientSession::SetTransport) with the run's seeded faults and the per-observation
// bookkeeping the farm's counters are made of. The session knows nothing of it: it sends and
// receives through a clients::DatagramTransport as on a robot.
//
// Faults (proto/farm.proto FarmFaults):
//   loss       real time: an observation is lost on the way out with probability
//              1 - sqrt(1 - loss), an answer on the way back with the same (so an exchange is
//              lost with `loss`); lockstep: drawn once per observation, before the tick
//              (WillDropNextSend), so the farm does not wait for an answer that cannot come.
//   delay_ms   + a uniform draw in [0, jitter_ms], added to each first answer to an
//              observation; an answer to this tick's observation pushed past the receive's
//              deadline is never seen (late).
// One generator per robot, seeded; its draws come in the same order as the exchanges.
//
// Thread-safety: one thread (the robot's daemon thread) sends, receives and reads the
// bookkeeping.
#pragma once

#include <cstdint>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "clients/udp_socket.h"
#include "proto/farm.pb.h"
#include "proto/wire.pb.h"

namespace morphd::farm {

class FaultyLink : public clients::DatagramTransport {
 public:
  // `inner` (the session's socket) is borrowed and must outlive this link.
  FaultyLink(clients::DatagramTransport* inner, const proto::FarmFaults& faults, bool lockstep,
             uint64_t seed);

  // Before each daemon tick: the tick's intended time, and forget the last send.
  void BeginTick(double intended_s);
  // Lockstep: whether the next observation sent will be lost (drawn now, used by that send).
  bool WillDropNextSend();

  bool SendTo(const sockaddr_in& to, std::span<const uint8_t> bytes) override;
  long Receive(std::span<uint8_t> buf, double timeout_s, sockaddr_in* from) override;

  // The bookkeeping, per observation sent: key (session id, sequence).
  struct Entry {
    double intended_s = 0;   // the tick's intended time
    bool dropped = false;    // lost on the way out
    bool answered = false;   // its first answer came (and was not lost on the way back)
    bool resolved_lost_pending = false;  // the tick ended without it: a late answer resolves it
    double answer_s = 0;     // when that answer was seen (delay included)
    int status = 0;          // its proto::ActionStatus
  };
  using Key = std::pair<uint64_t, uint64_t>;
  std::map<Key, Entry> pending_;
  std::vector<Key> late_answers_;  // answers to earlier ticks that came since the last look
  bool sent_this_tick_ = false;    // an observation went to SendTo in this tick
  Key last_key_{0, 0};             // and its key
  uint64_t dropped_out_ = 0, dropped_back_ = 0;

 private:
  double U() { return std::uniform_real_distribution<double>(0.0, 1.0)(rng_); }
  // What to do with one received datagram: pass it on (true, *delay_s set) or lose it.
  bool Judge(std::span<const uint8_t> datagram, double now_s, double* delay_s, bool* current);

  clients::DatagramTransport* inner_;
  proto::FarmFaults faults_;
  bool lockstep_;
  std::mt19937_64 rng_;
  double p_dir_ = 0;
  double tick_time_ = 0;
  int next_drop_ = -1;  // -1: not drawn; else the drawn loss of the next send (0 or 1)
  proto::Observation obs_;
  proto::Action action_;
};

}  // namespace morphd::farm
