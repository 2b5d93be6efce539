// A small policy server for the client tests, speaking the real wire protocol (proto/wire.h):
// TCP Hello -> SessionInfo, heartbeats acked, UDP observations answered with a fixed action.
// Its misbehaviours are the point: it can stop (like a killed process: every socket closed),
// go silent with the TCP session up, answer late, or answer garbage (NaN targets, bad MACs,
// junk bytes, wrong sequence numbers). Threads: one for TCP, one for UDP; setters are atomic.
#pragma once

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "clients/udp_socket.h"
#include "proto/observation.h"
#include "proto/wire.h"
#include "proto/wire.pb.h"

namespace morphd::testing {

class FakeServer {
 public:
  enum class Mode { kAnswer, kSilent, kLate, kNaN, kBadMac, kJunk, kWrongSeq, kShed };

  FakeServer() = default;
  ~FakeServer() { Stop(); }

  // Starts listening on its host (127.0.0.1 unless set_host; ports chosen on the first start,
  // kept on restarts).
  void Start() {
    if (running_) return;
    listen_fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    const int one = 1;
    ::setsockopt(listen_fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    sockaddr_in a = clients::ResolveIpv4(host_, tcp_port_);
    if (::bind(listen_fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0 ||
        ::listen(listen_fd_, 8) != 0)
      throw std::runtime_error("fake server: cannot listen");
    socklen_t n = sizeof a;
    ::getsockname(listen_fd_, reinterpret_cast<sockaddr*>(&a), &n);
    tcp_port_ = ntohs(a.sin_port);
    udp_.Open(host_, udp_port_);
    udp_port_ = udp_.local_port();
    running_ = true;
    tcp_thread_ = std::thread([this] { TcpLoop(); });
    udp_thread_ = std::thread([this] { UdpLoop(); });
  }
  // Closes every socket at once, as a killed server would.
  void Stop() {
    if (!running_.exchange(false)) return;
    tcp_thread_.join();
    udp_thread_.join();
    udp_.Close();
    ::close(listen_fd_);
  }

  // Fixed ports (before the first Start); 0 = any.
  void set_ports(uint16_t tcp, uint16_t udp) {
    tcp_port_ = tcp;
    udp_port_ = udp;
  }
  void set_host(const std::string& h) { host_ = h; }  // another loopback address (before Start)
  void set_mode(Mode m) { mode_ = m; }
  void set_delay_s(double s) { delay_s_ = s; }
  void set_credential(const std::string& c) { credential_ = c; }
  void set_action_value(float v) { action_value_ = v; }
  uint16_t tcp_port() const { return tcp_port_; }
  uint16_t udp_port() const { return udp_port_; }
  const std::string& host() const { return host_; }
  int sessions() const { return sessions_; }
  uint64_t observations() const { return observations_; }
  uint64_t answered() const { return answered_; }

 private:
  void TcpLoop() {
    std::vector<int> clients;
    std::map<int, wire::FrameReader> readers;
    while (running_) {
      std::vector<pollfd> fds{{listen_fd_, POLLIN, 0}};
      for (int c : clients) fds.push_back({c, POLLIN, 0});
      if (::poll(fds.data(), fds.size(), 10) <= 0) continue;
      if (fds[0].revents & POLLIN) {
        const int c = ::accept4(listen_fd_, nullptr, nullptr, SOCK_CLOEXEC);
        if (c >= 0) clients.push_back(c);
      }
      for (size_t i = 1; i < fds.size(); ++i) {
        if (!(fds[i].revents & (POLLIN | POLLHUP | POLLERR))) continue;
        const int c = fds[i].fd;
        char buf[4096];
        const ssize_t n = ::recv(c, buf, sizeof buf, 0);
        bool close_it = n <= 0;
        if (n > 0) readers[c].Append(std::string_view(buf, n));
        std::string frame;
        while (!close_it && readers[c].Next(&frame) == wire::FrameReader::Result::kFrame) {
          proto::ControlMessage in, out;
          if (!in.ParseFromString(frame)) { close_it = true; break; }
          if (in.has_hello()) {
            if (!credential_.empty() && in.hello().credential() != credential_) {
              out.mutable_refusal()->set_code(proto::REFUSAL_BAD_CREDENTIAL);
              out.mutable_refusal()->set_message("credential not accepted");
              close_it = true;
            } else {
              const uint64_t id = wire::RandomSessionId();
              const wire::SessionKey key = wire::RandomKey();
              {
                std::lock_guard<std::mutex> lock(mu_);
                keys_[id] = key;
              }
              auto* s = out.mutable_session();
              s->set_session_id(id);
              s->set_session_key(std::string(reinterpret_cast<const char*>(key.data()), key.size()));
              s->set_model_identity("fake-server");
              s->set_layout_version(obs::kLayoutVersion);
              s->set_control_period_ms(20);
              s->set_deadline_ms(10);
              s->set_udp_port(udp_port_);
              s->set_protocol_version(wire::kProtocolVersion);
              s->set_heartbeat_interval_ms(1000);
              ++sessions_;
            }
          } else if (in.has_heartbeat()) {
            out.mutable_heartbeat_ack()->set_client_time_us(in.heartbeat().client_time_us());
          } else if (in.has_goodbye()) {
            close_it = true;
            continue;
          } else {
            continue;
          }
          std::string bytes;
          wire::AppendFrame(out, &bytes);
          ::send(c, bytes.data(), bytes.size(), MSG_NOSIGNAL);
        }
        if (close_it) {
          ::close(c);
          readers.erase(c);
          clients.erase(std::find(clients.begin(), clients.end(), c));
          break;  // fds is stale now
        }
      }
    }
    for (int c : clients) ::close(c);
  }

  void UdpLoop() {
    std::vector<uint8_t> buf(wire::kMaxDatagram + 1);
    while (running_) {
      sockaddr_in from{};
      const long n = udp_.Receive(buf, 0.01, &from);
      if (n <= 0) continue;
      const auto d = std::span<const uint8_t>(buf.data(), static_cast<size_t>(n));
      wire::DatagramHeader h;
      if (wire::PeekDatagram(d, wire::DatagramKind::kObservation, &h) != wire::DatagramError::kNone)
        continue;
      wire::SessionKey key;
      {
        std::lock_guard<std::mutex> lock(mu_);
        auto it = keys_.find(h.session_id);
        if (it == keys_.end()) continue;
        key = it->second;
      }
      std::string_view payload;
      proto::Observation obs;
      if (wire::OpenDatagram(d, key, &payload) != wire::DatagramError::kNone ||
          !obs.ParseFromArray(payload.data(), static_cast<int>(payload.size())))
        continue;
      ++observations_;
      const Mode mode = mode_;
      if (mode == Mode::kSilent) continue;
      if (mode == Mode::kLate)
        std::this_thread::sleep_for(std::chrono::duration<double>(delay_s_.load()));
      proto::Action act;
      act.set_sequence(mode == Mode::kWrongSeq ? obs.sequence() + 1000 : obs.sequence());
      act.set_status(mode == Mode::kShed ? proto::ACTION_SHED : proto::ACTION_OK);
      if (mode != Mode::kShed)
        for (int j = 0; j < obs::kActionDim; ++j)
          act.add_joint_targets(mode == Mode::kNaN && j == 2 ? std::nanf("") : action_value_.load());
      act.set_client_send_time_us(obs.client_send_time_us());
      std::string out;
      wire::SealDatagram(wire::DatagramKind::kAction, h.session_id, key, act.SerializeAsString(), &out);
      if (mode == Mode::kBadMac) out[out.size() - 1] ^= 0x55;
      if (mode == Mode::kJunk) for (auto& ch : out) ch = static_cast<char>(0xa5);
      udp_.SendTo(from, std::span<const uint8_t>(reinterpret_cast<const uint8_t*>(out.data()), out.size()));
      ++answered_;
    }
  }

  std::atomic<bool> running_{false};
  std::atomic<Mode> mode_{Mode::kAnswer};
  std::atomic<double> delay_s_{0.0};
  std::atomic<float> action_value_{0.0f};
  std::string credential_;  // "" = none asked (as the real server's default)
  std::string host_ = "127.0.0.1";
  uint16_t tcp_port_ = 0, udp_port_ = 0;
  int listen_fd_ = -1;
  clients::UdpSocket udp_;
  std::thread tcp_thread_, udp_thread_;
  std::mutex mu_;
  std::map<uint64_t, wire::SessionKey> keys_;
  std::atomic<int> sessions_{0};
  std::atomic<uint64_t> observations_{0}, answered_{0};
};

}  // namespace morphd::testing
