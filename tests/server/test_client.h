// A small blocking robot client for the server tests, written against proto/README.md with
// plain POSIX sockets (independent of the server's Asio code): TCP frames, UDP datagrams
// sealed with the session key, timeouts by poll(). Not thread-safe; one per simulated robot.
#pragma once

#include <cstdint>
#include <optional>
#include <string>

#include "proto/robot.pb.h"
#include "proto/wire.h"
#include "proto/wire.pb.h"

namespace morphd::testing {

proto::RobotProfile Go1Profile();
proto::RobotProfile Stoch4Profile();
proto::RobotProfile Stoch5Profile();
proto::Hello MakeHello(const proto::RobotProfile& p, const std::string& credential);

class TestClient {
 public:
  explicit TestClient(uint16_t tcp_port);  // connects to 127.0.0.1; aborts the test on failure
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

  uint64_t session_id() const { return session_id_; }
  const wire::SessionKey& key() const { return key_; }
  const proto::SessionInfo& info() const { return info_; }
  int udp_fd() const { return udp_; }

 private:
  int tcp_ = -1, udp_ = -1;
  wire::FrameReader reader_;
  uint64_t session_id_ = 0;
  wire::SessionKey key_{};
  proto::SessionInfo info_;
};

// An observation with a plausible random history (seeded), command and gait.
proto::Observation RandomObservation(uint64_t sequence, uint64_t seed);

}  // namespace morphd::testing
