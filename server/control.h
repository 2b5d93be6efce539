// One control-plane (TCP) connection: reads length-prefixed ControlMessage frames
// (proto/wire.h FrameReader), answers a Hello with a SessionInfo or a typed Refusal, keeps the
// session with heartbeats and health, sends notices, and ends the session on Goodbye, close,
// a malformed or oversized frame, a write queue the peer does not drain, or silence beyond
// the hello / session timeout (half-open peers).
//
// Thread-safety: every handler runs on the connection's strand (the socket's executor); Send()
// and Close() may be called from any thread (they post onto the strand). Never throws out of
// a handler; socket errors are std::error_code values.
#pragma once

#include <asio/ip/tcp.hpp>
#include <asio/steady_timer.hpp>
#include <array>
#include <deque>
#include <memory>
#include <string>

#include "proto/wire.h"
#include "proto/wire.pb.h"
#include "server/core.h"

namespace morphd::server {

class ControlConnection : public std::enable_shared_from_this<ControlConnection> {
 public:
  ControlConnection(asio::ip::tcp::socket socket, ServerCore* core, uint64_t number);
  ~ControlConnection();
  void Start();
  void Send(const proto::ControlMessage& m);         // thread-safe
  void SendAndClose(const proto::ControlMessage& m);  // thread-safe: flushes, then closes

 private:
  enum class State { kAwaitHello, kSession, kClosing, kClosed };
  void Read();
  void OnRead(const std::error_code& ec, size_t n);
  void OnFrame(const std::string& frame);
  void OnHello(const proto::Hello& h);
  void Refuse(proto::RefusalCode code, const std::string& message);
  void Queue(const proto::ControlMessage& m);
  void Write();
  void ArmTimer(int ms);
  void CloseNow(const std::string& why);

  asio::ip::tcp::socket socket_;
  asio::steady_timer timer_;
  ServerCore* core_;
  const uint64_t number_;
  std::string peer_;
  State state_ = State::kAwaitHello;
  std::array<char, 4096> read_buf_;
  wire::FrameReader reader_;
  std::deque<std::string> out_;
  bool writing_ = false;
  std::shared_ptr<Session> session_;
};

}  // namespace morphd::server
