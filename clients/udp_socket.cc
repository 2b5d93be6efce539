#include "clients/udp_socket.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <poll.h>
#include <time.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <stdexcept>

namespace morphd::clients {

double MonotonicSeconds() {
  return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count();
}

sockaddr_in ResolveIpv4(const std::string& host, uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  if (host.empty() || host == "0.0.0.0") {
    a.sin_addr.s_addr = htonl(INADDR_ANY);
    return a;
  }
  if (inet_pton(AF_INET, host.c_str(), &a.sin_addr) == 1) return a;
  addrinfo hints{}, *res = nullptr;
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  if (getaddrinfo(host.c_str(), nullptr, &hints, &res) != 0 || res == nullptr)
    throw std::runtime_error("cannot resolve host '" + host + "'");
  a.sin_addr = reinterpret_cast<sockaddr_in*>(res->ai_addr)->sin_addr;
  freeaddrinfo(res);
  return a;
}

std::string FormatAddress(const sockaddr_in& a) {
  char buf[INET_ADDRSTRLEN] = {0};
  inet_ntop(AF_INET, &a.sin_addr, buf, sizeof buf);
  return std::string(buf) + ":" + std::to_string(ntohs(a.sin_port));
}

UdpSocket::~UdpSocket() { Close(); }

void UdpSocket::Open(const std::string& bind_host, uint16_t port) {
  Close();
  const sockaddr_in a = ResolveIpv4(bind_host, port);
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error(std::string("socket(): ") + std::strerror(errno));
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0) {
    const std::string e = std::strerror(errno);
    Close();
    throw std::runtime_error("cannot bind UDP " + FormatAddress(a) + ": " + e);
  }
}

void UdpSocket::Close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

uint16_t UdpSocket::local_port() const {
  sockaddr_in a{};
  socklen_t n = sizeof a;
  if (fd_ < 0 || ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &n) != 0) return 0;
  return ntohs(a.sin_port);
}

bool UdpSocket::SendTo(const sockaddr_in& to, std::span<const uint8_t> bytes) {
  if (fd_ < 0) return false;
  const ssize_t n = ::sendto(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL,
                             reinterpret_cast<const sockaddr*>(&to), sizeof to);
  return n == static_cast<ssize_t>(bytes.size());
}

long UdpSocket::Receive(std::span<uint8_t> buf, double timeout_s, sockaddr_in* from) {
  if (fd_ < 0) return -1;
  pollfd p{fd_, POLLIN, 0};
  timespec ts{};
  if (timeout_s > 0) {
    ts.tv_sec = static_cast<time_t>(timeout_s);
    ts.tv_nsec = static_cast<long>((timeout_s - static_cast<double>(ts.tv_sec)) * 1e9);
  }
  const int r = ::ppoll(&p, 1, &ts, nullptr);
  if (r == 0) return 0;
  if (r < 0) return errno == EINTR ? 0 : -1;
  sockaddr_in a{};
  socklen_t n = sizeof a;
  const ssize_t got = ::recvfrom(fd_, buf.data(), buf.size(), MSG_DONTWAIT | MSG_TRUNC,
                                 reinterpret_cast<sockaddr*>(&a), &n);
  if (got < 0) return (errno == EAGAIN || errno == EWOULDBLOCK || errno == ECONNREFUSED) ? 0 : -1;
  if (from) *from = a;
  // A datagram longer than the buffer is reported with its full length; callers drop it.
  return static_cast<long>(got);
}

}  // namespace morphd::clients
