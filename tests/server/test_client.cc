#include "tests/server/test_client.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <chrono>
#include <cstring>
#include <random>

#include "proto/observation.h"

namespace morphd::testing {
namespace {

proto::RobotProfile Profile(double bl, double bw, double al, double tl, double sl, double bm,
                            double am, double tm, double sm) {
  proto::RobotProfile p;
  p.set_body_length(bl);
  p.set_body_width(bw);
  p.set_abduction_length(al);
  p.set_thigh_length(tl);
  p.set_shank_length(sl);
  p.set_base_mass(bm);
  p.set_abduction_mass(am);
  p.set_thigh_mass(tm);
  p.set_shank_mass(sm);
  return p;
}

sockaddr_in Loopback(uint16_t port) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(port);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  return a;
}

bool WaitReadable(int fd, int timeout_ms) {
  pollfd p{fd, POLLIN, 0};
  return ::poll(&p, 1, timeout_ms) > 0;
}

}  // namespace

proto::RobotProfile Go1Profile() { return Profile(0.40, 0.13, 0.08, 0.23, 0.24, 4.80, 0.51, 0.89, 0.16); }
proto::RobotProfile Stoch4Profile() { return Profile(0.54, 0.20, 0.12, 0.30, 0.35, 9.75, 0.94, 2.49, 0.38); }
proto::RobotProfile Stoch5Profile() { return Profile(0.67, 0.26, 0.135, 0.35, 0.35, 38.07, 2.61, 4.88, 1.5); }

proto::Hello MakeHello(const proto::RobotProfile& p, const std::string& credential) {
  proto::Hello h;
  h.set_protocol_version(wire::kProtocolVersion);
  h.set_client_name("server-test");
  *h.mutable_profile() = p;
  h.set_credential(credential);
  h.set_layout_version(obs::kLayoutVersion);
  h.set_robot_name("test");
  return h;
}

TestClient::TestClient(uint16_t tcp_port, std::shared_ptr<tls::Context> tls) {
  tcp_ = ::socket(AF_INET, SOCK_STREAM, 0);
  const sockaddr_in a = Loopback(tcp_port);
  if (::connect(tcp_, reinterpret_cast<const sockaddr*>(&a), sizeof a) != 0)
    ADD_FAILURE() << "connect to 127.0.0.1:" << tcp_port << " failed: " << std::strerror(errno);
  int one = 1;
  ::setsockopt(tcp_, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  if (tls) {
    tls_ = std::make_unique<tls::ClientChannel>(std::move(tls));
    tls_ok_ = tls_->Handshake(tcp_, "127.0.0.1", 2.0, &tls_error_);
  }
}

long TestClient::Recv(char* buf, size_t n, int timeout_ms) {
  if (tls_) return tls_->Read(buf, n, timeout_ms / 1000.0);
  if (!WaitReadable(tcp_, timeout_ms)) return 0;
  const ssize_t r = ::recv(tcp_, buf, n, 0);
  return r > 0 ? r : -1;
}

TestClient::~TestClient() {
  if (tcp_ >= 0) ::close(tcp_);
  if (udp_ >= 0) ::close(udp_);
}

void TestClient::SendBytes(const std::string& bytes) {
  if (tls_) {
    tls_->Write(bytes, 2.0);
    return;
  }
  size_t off = 0;
  while (off < bytes.size()) {
    const ssize_t n = ::send(tcp_, bytes.data() + off, bytes.size() - off, MSG_NOSIGNAL);
    if (n <= 0) return;
    off += static_cast<size_t>(n);
  }
}

void TestClient::SendFrame(const proto::ControlMessage& m) {
  std::string s;
  wire::AppendFrame(m, &s);
  SendBytes(s);
}

std::optional<proto::ControlMessage> TestClient::ReadFrame(int timeout_ms) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  std::string frame;
  while (true) {
    if (reader_.Next(&frame) == wire::FrameReader::Result::kFrame) {
      proto::ControlMessage m;
      if (!m.ParseFromString(frame)) return std::nullopt;
      return m;
    }
    const int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                          until - std::chrono::steady_clock::now())
                                          .count());
    if (left <= 0) return std::nullopt;
    char buf[4096];
    const long n = Recv(buf, sizeof buf, left);
    if (n <= 0) return std::nullopt;
    reader_.Append(std::string_view(buf, static_cast<size_t>(n)));
  }
}

bool TestClient::WaitClosed(int timeout_ms) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (true) {
    const int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                          until - std::chrono::steady_clock::now())
                                          .count());
    if (left <= 0) return false;
    char buf[4096];
    if (tls_) {
      const long n = tls_->Read(buf, sizeof buf, left / 1000.0);
      if (n < 0) return true;
      if (n == 0) return false;
      continue;
    }
    if (!WaitReadable(tcp_, left)) return false;
    const ssize_t n = ::recv(tcp_, buf, sizeof buf, 0);
    if (n == 0) return true;
    if (n < 0) return errno == ECONNRESET;
  }
}

proto::ControlMessage TestClient::Handshake(const proto::Hello& h) {
  proto::ControlMessage m;
  *m.mutable_hello() = h;
  SendFrame(m);
  auto r = ReadFrame();
  if (!r) {
    ADD_FAILURE() << "no answer to Hello";
    return {};
  }
  if (r->has_session()) {
    info_ = r->session();
    session_id_ = info_.session_id();
    EXPECT_EQ(info_.session_key().size(), wire::kKeySize);
    std::memcpy(key_.data(), info_.session_key().data(), std::min(key_.size(), info_.session_key().size()));
    udp_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    const sockaddr_in a = Loopback(static_cast<uint16_t>(info_.udp_port()));
    ::connect(udp_, reinterpret_cast<const sockaddr*>(&a), sizeof a);
  }
  return *r;
}

std::string TestClient::Seal(const proto::Observation& o) const {
  std::string d;
  wire::SealDatagram(wire::DatagramKind::kObservation, session_id_, key_, o.SerializeAsString(), &d);
  return d;
}

void TestClient::RetargetUdp(uint16_t udp_port) {
  if (udp_ < 0) udp_ = ::socket(AF_INET, SOCK_DGRAM, 0);
  const sockaddr_in a = Loopback(udp_port);
  ::connect(udp_, reinterpret_cast<const sockaddr*>(&a), sizeof a);
}

void TestClient::SendDatagram(const std::string& bytes) { ::send(udp_, bytes.data(), bytes.size(), 0); }

void TestClient::SendObservation(const proto::Observation& o) { SendDatagram(Seal(o)); }

std::optional<proto::Action> TestClient::ReadAction(int timeout_ms) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(timeout_ms);
  while (true) {
    const int left = static_cast<int>(std::chrono::duration_cast<std::chrono::milliseconds>(
                                          until - std::chrono::steady_clock::now())
                                          .count());
    if (left <= 0 || !WaitReadable(udp_, left)) return std::nullopt;
    uint8_t buf[4096];
    const ssize_t n = ::recv(udp_, buf, sizeof buf, 0);
    if (n <= 0) continue;
    std::span<const uint8_t> d(buf, static_cast<size_t>(n));
    wire::DatagramHeader h;
    std::string_view payload;
    if (wire::PeekDatagram(d, wire::DatagramKind::kAction, &h) != wire::DatagramError::kNone ||
        h.session_id != session_id_ || wire::OpenDatagram(d, key_, &payload) != wire::DatagramError::kNone) {
      ADD_FAILURE() << "a reply datagram did not authenticate";
      continue;
    }
    proto::Action a;
    if (!a.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      ADD_FAILURE() << "a reply did not parse";
      continue;
    }
    return a;
  }
}

proto::Observation RandomObservation(uint64_t sequence, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(-0.5f, 0.5f);
  proto::Observation o;
  o.set_sequence(sequence);
  o.set_client_send_time_us(1000 + sequence);
  for (int t = 0; t < obs::kHistoryLength; ++t) {
    for (int i = 0; i < obs::kStepDim; ++i) {
      float v = u(rng);
      if (i == 2) v = -1.f + 0.05f * v;  // gravity mostly down
      o.add_history(v);
    }
  }
  o.add_command(0.5f);
  o.add_command(0.f);
  o.add_command(0.1f * u(rng));
  o.add_gait(0.5f);
  o.add_gait(0.f);
  o.add_gait(0.f);
  return o;
}

}  // namespace morphd::testing
