// The client session with the policy server (proto/wire.proto, proto/README.md "Wire
// protocol"): a control thread keeps a TCP session with the first reachable server of the
// list (Hello -> SessionInfo, heartbeats, notices; inside TLS 1.3 when SessionConfig.tls is
// set, the server authenticated by the fleet CA and its host name, the certificate files read
// again on every connection; without TLS only a loopback server is allowed unless
// insecure_no_tls), reconnects with doubling back-off, and
// fails over to the next server when the current one refuses, closes, or stops answering for
// SessionConfig.failover_after_s of observations; each new session starts its sequence numbers afresh. The
// data plane (one UDP datagram each way per tick, HMAC as the server does) is driven by the
// caller's control loop through Exchange(), over the session's UDP socket or the
// DatagramTransport given to SetTransport().
//
// Thread-safety: Start/Stop by the owner; Exchange from one control thread; counters() and
// connected() from any thread. Exchange never throws and never blocks past its deadline.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "clients/udp_socket.h"
#include "proto/client.pb.h"
#include "proto/observation.h"
#include "proto/robot.pb.h"
#include "proto/wire.h"
#include "proto/wire.pb.h"

namespace morphd::clients {

struct ControlStream;  // session.cc: the control connection, plaintext or TLS

struct SessionCounters {
  uint64_t sessions = 0;       // sessions opened
  uint64_t failovers = 0;      // switches to another server
  uint64_t connect_failures = 0;
  uint64_t refusals = 0;
  uint64_t sent = 0;           // observations sent
  uint64_t answered = 0;       // usable actions (OK / DEGRADED, 12 finite targets)
  uint64_t late = 0;           // no usable answer by the deadline
  uint64_t error_status = 0;   // answers without targets (SHED, DEADLINE_EXCEEDED, ...)
  uint64_t garbage = 0;        // datagrams dropped: bad envelope, MAC, payload, unknown sequence
  uint64_t stale = 0;          // authentic answers to an older tick (already counted late)
};

class ClientSession {
 public:
  // `robot` supplies the profile and name for the Hello. Throws ConfigError on a bad config
  // (no servers, bad times).
  ClientSession(const proto::SessionConfig& config, const proto::RobotDescription& robot);
  ~ClientSession();

  void Start();
  void Stop();

  // Sends this tick's observation and waits until `deadline_s` (monotonic) for its answer.
  // Returns the 12 joint targets of an OK/DEGRADED answer, else nullopt (no session, late,
  // error status, garbage). Non-finite targets are returned as they came: the safety layer
  // (clients/safety.h) is the one place that judges them.
  std::optional<obs::Action> Exchange(const obs::PolicyInput& input, double deadline_s);

  // The data plane's datagrams go through `transport` instead of the session's own socket
  // (null: the socket again); borrowed, must outlive the session's use. A wrapper reaches the
  // socket through socket() (sim/farm/farm_link.h injects its faults so). Call before
  // Start(), or from the Exchange thread.
  void SetTransport(DatagramTransport* transport) { transport_ = transport ? transport : &udp_; }
  DatagramTransport& socket() { return udp_; }
  // Sequence number of the last observation Exchange() built (0 before the first).
  uint64_t last_sequence() const { return sequence_; }

  bool connected() const { return active_.load(); }
  // Index in SessionConfig.server of the endpoint in use (or being tried); -1 when none.
  int server_index() const { return server_index_.load(); }
  // "ip:port" of the server in use (or being tried), "" when none.
  std::string server_address() const;
  // This robot's id for the rendezvous ranking (SessionConfig.robot_id or its default).
  const std::string& robot_id() const { return robot_id_; }
  uint64_t session_id() const;
  SessionCounters counters() const;

 private:
  struct Live {  // the data-plane view of the current session
    uint64_t id = 0;
    wire::SessionKey key{};
    sockaddr_in udp{};
    uint64_t generation = 0;
    std::string token;     // SessionInfo.session_token ("" = none)
    // The control session ended but the token lets any replica serve this one: observations
    // go on, to the replica the control thread tries next, until a new session opens.
    bool orphan = false;
  };
  // One address to try: endpoint `endpoint` of the config resolved to `address`.
  struct Candidate {
    int endpoint = 0;
    sockaddr_in address{};
  };
  void ControlLoop();
  // Every configured endpoint resolved (clients/discovery.h), each name's addresses ranked for
  // this robot; endpoints that do not resolve are logged and left out.
  std::vector<Candidate> Candidates();
  // Runs one session on `c` until it ends; false if it never opened: Connect, AskForSession,
  // then KeepSession until it ends. `moved`: `c` is another server than the last session's
  // (counted as a failover when it opens).
  bool RunSession(const Candidate& c, bool moved);
  // TCP (and the TLS handshake) to `c`; false (logged, counted) when it fails.
  bool Connect(const Candidate& c, const std::string& where, ControlStream* cs);
  // Hello -> SessionInfo (checked: key, id, UDP port) or Refusal; false (logged) unless a
  // session opened.
  bool AskForSession(const std::string& where, ControlStream* cs, wire::FrameReader* reader,
                     proto::SessionInfo* si);
  // Heartbeats, the server's frames and the silence watch until the session ends; says why.
  std::string KeepSession(ControlStream* cs, wire::FrameReader* reader, const proto::SessionInfo& si);

  proto::SessionConfig config_;
  std::string robot_id_;
  bool tls_ = false;  // config_.tls is configured
  proto::Hello hello_;
  std::thread thread_;
  std::atomic<bool> running_{false};
  std::atomic<bool> active_{false};
  std::atomic<int> server_index_{-1};
  // Monotonic time of the oldest observation still without a usable answer (0 = none):
  // silence only counts while the robot is asking.
  std::atomic<double> unanswered_since_s_{0};
  mutable std::mutex mu_;
  Live live_;                  // guarded by mu_
  std::string server_address_;  // guarded by mu_
  SessionCounters counters_;   // guarded by mu_
  // Data plane state, owned by the Exchange thread.
  UdpSocket udp_;
  DatagramTransport* transport_ = &udp_;
  uint64_t seen_generation_ = 0;
  uint64_t sequence_ = 0;
  std::string out_, payload_;
  proto::Observation obs_;
  proto::Action action_;
};

}  // namespace morphd::clients
