// A small blocking robot client for the server tests, written against proto/README.md with
// plain POSIX sockets (independent of the server's Asio code): TCP frames, UDP datagrams
// sealed with the session key, timeouts by poll(). Not thread-safe; one per simulated robot.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "proto/robot.pb.h"
#include "proto/tls.h"
#include "proto/wire.h"
#include "proto/wire.pb.h"

namespace morphd::testing {

proto::RobotProfile Go1Profile();
proto::RobotProfile Stoch4Profile();
proto::RobotProfile Stoch5Profile();
proto::Hello MakeHello(const proto::RobotProfile& p, const std::string& credential);

class TestClient {
 public:
  // Connects to 127.0.0.1 (a test failure if it cannot); with `tls`, handshakes too (the
  // outcome in tls_ok() / tls_error(); the server's certificate must name 127.0.0.1).
  explicit TestClient(uint16_t tcp_port, std::shared_ptr<tls::Context> tls = nullptr);
  ~TestClient();
  TestClient(const TestClient&) = delete;
  TestClient& operator=(const TestClient&) = delete;

  // Control plane
  void SendFrame(const proto::ControlMessage& m);
  void SendBytes(const std::string& bytes);  // raw TCP bytes
  // The next frame, or nullopt on timeout / close.
  std::optional<proto::ControlMessage> ReadFrame(int timeout_ms = 2000);
  // True when the server closed the connection within the timeout (frames before are skipped).
  bool WaitClosed(int timeout_ms = 2000);
  // Sends Hello, reads the answer; on SessionInfo remembers id/key/port and opens UDP.
  proto::ControlMessage Handshake(const proto::Hello& h);

  // Data plane
  void SendObservation(const proto::Observation& o);
  void SendDatagram(const std::string& bytes);
  // The next Action that authenticates, or nullopt on timeout.
  std::optional<proto::Action> ReadAction(int timeout_ms = 2000);
  std::string Seal(const proto::Observation& o) const;
  // Sends datagrams to `udp_port` on 127.0.0.1 from now on (opening the socket if needed): a
  // replica other than the one that answered the Hello.
  void RetargetUdp(uint16_t udp_port);
  // Seals and reads as session `id` with `key` (one this client did not open itself).
  void AdoptSession(uint64_t id, const wire::SessionKey& key) {
    session_id_ = id;
    key_ = key;
  }

  uint64_t session_id() const { return session_id_; }
  const wire::SessionKey& key() const { return key_; }
  const proto::SessionInfo& info() const { return info_; }
  int udp_fd() const { return udp_; }
  bool tls_ok() const { return tls_ok_; }
  // Why the handshake or the last read failed ("" if it did not).
  std::string tls_error() const { return tls_error_.empty() && tls_ ? tls_->error() : tls_error_; }
  std::string server_identity() const { return tls_ ? tls_->peer_common_name() : ""; }

 private:
  // Reads into buf within timeout_ms: > 0 bytes, 0 timeout, -1 closed.
  long Recv(char* buf, size_t n, int timeout_ms);
  int tcp_ = -1, udp_ = -1;
  std::unique_ptr<tls::ClientChannel> tls_;
  bool tls_ok_ = false;
  std::string tls_error_;
  wire::FrameReader reader_;
  uint64_t session_id_ = 0;
  wire::SessionKey key_{};
  proto::SessionInfo info_;
};

// An observation with a plausible random history (seeded), command and gait.
proto::Observation RandomObservation(uint64_t sequence, uint64_t seed);

}  // namespace morphd::testing
