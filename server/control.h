// One control-plane (TCP) connection: reads length-prefixed ControlMessage frames
// (proto/wire.h FrameReader), answers a Hello with a SessionInfo or a typed Refusal, keeps the
// session with heartbeats and health, sends notices, and ends the session on Goodbye, close,
// a malformed or oversized frame, a write queue the peer does not drain, or silence beyond
// the hello / session timeout (half-open peers). Until its Hello is answered with a session the
// connection holds a place in ServerCore's bound on pending connections (Server::Accept took
// it); notices go only to connections with a session.
//
// Thread-safety: every handler runs on the connection's strand (the socket's executor); Send()
// and Close() may be called from any thread (they post onto the strand). Never throws out of
// a handler; socket errors are std::error_code values.
#pragma once

#include <asio/ip/tcp.hpp>
#include <asio/ssl/stream.hpp>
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
  // `address`: the peer's IP, whose pending place the caller took (ServerCore::AddPending).
  // `tls`: the material to handshake with, null for plaintext.
  ControlConnection(asio::ip::tcp::socket socket, ServerCore* core, uint64_t number,
                    std::string address, std::shared_ptr<const ServerTls> tls);
  ~ControlConnection();
  void Start();
  // Thread-safe; dropped unless the connection has an open session (notices, acks).
  void Send(const proto::ControlMessage& m);
  // Thread-safe: flushes, then closes. A connection without a session gets `refusal` instead
  // (the first frame a robot reads is always SessionInfo or Refusal).
  void SendAndClose(const proto::ControlMessage& m, proto::RefusalCode refusal);
  // Thread-safe: after a reload, ends the session if its certificate is now revoked or its
  // identity no longer allowed (Goodbye saying which).
  void Recheck(std::shared_ptr<const ServerTls> now);

 private:
  enum class State { kAwaitHello, kSession, kClosing, kClosed };
  void OnHandshake(const std::error_code& ec);
  void Read();
  void OnRead(const std::error_code& ec, size_t n);
  void OnFrame(const std::string& frame);
  void OnHello(const proto::Hello& h);
  void Refuse(proto::RefusalCode code, const std::string& message);
  void Queue(const proto::ControlMessage& m);
  void Write();
  void ArmTimer(int ms);
  void CloseNow(const std::string& why);
  void LeavePending();

  std::shared_ptr<const ServerTls> tls_;  // null: plaintext (stream_'s TLS layer unused)
  asio::ssl::stream<asio::ip::tcp::socket> stream_;
  asio::steady_timer timer_;
  ServerCore* core_;
  const uint64_t number_;
  std::string address_, peer_;
  bool pending_ = true;  // holds a place in the bound before Hello
  State state_ = State::kAwaitHello;
  std::array<char, 4096> read_buf_;
  wire::FrameReader reader_;
  std::deque<std::string> out_;
  bool writing_ = false;
  std::shared_ptr<Session> session_;
  std::string identity_;      // the robot certificate's common name (TLS)
  X509* peer_cert_ = nullptr;  // owned (TLS)
};

}  // namespace morphd::server
