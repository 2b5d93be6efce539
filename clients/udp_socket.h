// A small IPv4 UDP socket on POSIX calls, with receive timeouts, used by the robot links, the
// client session and the simulated robots, and the datagram interface the client session's
// data plane sends and receives through (DatagramTransport: the session's own UdpSocket, or
// a wrapper around it such as the farm's fault injection, sim/farm/farm_link.h).
// Never throws from Send/Receive (errors are return values); Open throws std::runtime_error
// naming the address. Not thread-safe: one owner thread per socket (a socket may be sent from
// one thread while another receives).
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

// Sending and receiving datagrams, as ClientSession's data plane does.
class DatagramTransport {
 public:
  virtual ~DatagramTransport() = default;
  // Returns false on a send error.
  virtual bool SendTo(const sockaddr_in& to, std::span<const uint8_t> bytes) = 0;
  // Waits up to timeout_s (0 = poll) for one datagram; returns its size, 0 on timeout,
  // -1 on error. `from` may be null. A datagram longer than `buf` is reported with its full
  // length (the caller drops it).
  virtual long Receive(std::span<uint8_t> buf, double timeout_s, sockaddr_in* from) = 0;
};

class UdpSocket final : public DatagramTransport {
 public:
  UdpSocket() = default;
  ~UdpSocket() override;
  UdpSocket(const UdpSocket&) = delete;
  UdpSocket& operator=(const UdpSocket&) = delete;

  // Binds to host:port (port 0 = any). Throws std::runtime_error.
  void Open(const std::string& bind_host, uint16_t port);
  void Close();
  bool is_open() const { return fd_ >= 0; }
  uint16_t local_port() const;

  bool SendTo(const sockaddr_in& to, std::span<const uint8_t> bytes) override;
  long Receive(std::span<uint8_t> buf, double timeout_s, sockaddr_in* from) override;

 private:
  int fd_ = -1;
};

// Monotonic clock, seconds.
double MonotonicSeconds();

}  // namespace morphd::clients
