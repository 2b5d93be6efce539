// Shared test fixtures for the client tests: a Go1-like robot description and a kinematic
// fake Go1 that speaks the real low-level UDP wire (clients/go1_wire.h): it answers every
// LowCmd with a LowState (in the firmware variant it is given) whose joints follow the
// commanded targets through a first-order lag (zero stiffness lets them sag toward the joint's
// lower limit). With `corrupt_crc` every state's checksum is wrong under both rules (a firmware
// this daemon does not know). No physics: the simulated robots of sim/bridge/ are the
// physical check.
#pragma once

#include <atomic>
#include <cmath>
#include <mutex>
#include <thread>

#include "clients/go1_wire.h"
#include "clients/udp_socket.h"
#include "proto/robot.h"
#include "proto/textproto.h"
#include "tests/support/robots.h"

namespace morphd::testing {

class KinematicGo1 {
 public:
  explicit KinematicGo1(clients::go1::StateVariant variant = {}, bool corrupt_crc = false)
      : variant_(variant), corrupt_crc_(corrupt_crc) {
    socket_.Open("127.0.0.1", 0);
    const JointArray q0 = DefaultJointAngles(Go1Description());
    for (int j = 0; j < kNumJoints; ++j) q_[j] = q0[j];
    running_ = true;
    thread_ = std::thread([this] { Loop(); });
  }
  ~KinematicGo1() {
    running_ = false;
    thread_.join();
  }
  uint16_t port() const { return socket_.local_port(); }
  double q(int j) const { return q_[j].load(); }
  void set_roll(float r) { roll_ = r; }
  uint64_t commands() const { return commands_; }
  // The last command received, as decoded (wire motor order).
  clients::go1::LowCmd last_command() const {
    std::lock_guard<std::mutex> lock(mu_);
    return last_;
  }

 private:
  void Loop() {
    uint8_t buf[2048];
    while (running_) {
      sockaddr_in from{};
      const long n = socket_.Receive(buf, 0.01, &from);
      if (n <= 0) continue;
      clients::go1::LowCmd cmd;
      if (!clients::go1::DecodeLowCmd(std::span<const uint8_t>(buf, n), &cmd).empty()) continue;
      ++commands_;
      {
        std::lock_guard<std::mutex> lock(mu_);
        last_ = cmd;
      }
      clients::go1::LowState st;
      st.rpy = {roll_.load(), 0.f, 0.f};
      for (int j = 0; j < kNumJoints; ++j) {
        const auto& m = cmd.motor[clients::go1::WireMotorOfJoint(j)];
        double q = q_[j];
        q += (m.kp > 0 ? 0.2 * (m.q - q) : -0.001);  // 2 ms per command: a lag of ~10 ms
        q_[j] = q;
        st.motor[clients::go1::WireMotorOfJoint(j)].q = static_cast<float>(q);
      }
      std::array<uint8_t, clients::go1::kLowStateMaxSize> out{};
      const size_t size = clients::go1::EncodeLowState(st, variant_, out);
      if (corrupt_crc_) out[803] ^= 0x5a;
      socket_.SendTo(from, std::span<const uint8_t>(out.data(), size));
    }
  }
  const clients::go1::StateVariant variant_;
  const bool corrupt_crc_;
  clients::UdpSocket socket_;
  std::thread thread_;
  mutable std::mutex mu_;
  clients::go1::LowCmd last_;  // guarded by mu_
  std::atomic<bool> running_{false};
  std::array<std::atomic<double>, kNumJoints> q_{};
  std::atomic<float> roll_{0.f};
  std::atomic<uint64_t> commands_{0};
};

}  // namespace morphd::testing
