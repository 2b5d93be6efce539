// A small IPv4 UDP socket on POSIX calls, with receive timeouts, used by the robot links, the
// client session and the simulated robots. Never throws from Send/Receive (errors are return
// values); Open throws std::runtime_error naming the address. Not thread-safe: one owner
// thread per socket (a socket may be sent from one thread while another receives).
#pragma once

#include <netinet/in.h>

#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace morphd::clients {

// Resolves "host" (name or dotted quad) and port. Throws std::runtime_error when it cannot.
sockaddr_in ResolveIpv4(const std::string& host, uint16_t port);
std::string FormatAddress(const sockaddr_in& a);  // "127.0.0.1:8007"

class UdpSocket {
 public:
  UdpSocket() = default;
  ~UdpSocket();
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  // Binds to host:port (port 0 = any). Throws std::runtime_error.
  void Open(const std::string& bind_host, uint16_t port);
  void Close();
  bool is_open() const { return fd_ >= 0; }
  uint16_t local_port() const;

  // Returns false on a send error.
  bool SendTo(const sockaddr_in& to, std::span<const uint8_t> bytes);
  // Waits up to timeout_s (0 = poll) for one datagram; returns its size, 0 on timeout,
  // -1 on error. `from` may be null.
  long Receive(std::span<uint8_t> buf, double timeout_s, sockaddr_in* from);

 private:
  int fd_ = -1;
};

// Monotonic clock, seconds.
double MonotonicSeconds();

}  // namespace morphd::clients
