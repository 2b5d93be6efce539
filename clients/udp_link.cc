#include "clients/udp_link.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "clients/go1_wire.h"
#include "clients/stoch5_wire.h"
#include "proto/logging.h"
#include "proto/textproto.h"

namespace morphd::clients {
namespace {

class Go1Codec : public LinkCodec {
 public:
  explicit Go1Codec(bool crc_xor) : crc_xor_(crc_xor) {}
  std::string name() const override { return "go1"; }
  void EncodeCommand(const JointCommand& cmd, uint32_t, std::vector<uint8_t>* out) override {
    go1::LowCmd c;
    for (int j = 0; j < kNumJoints; ++j) {
      // Damping is servo mode with zero stiffness: the same on every firmware.
      c.motor[go1::WireMotorOfJoint(j)] = {go1::kModeServo, static_cast<float>(cmd.q[j]), 0.f,
                                           0.f, static_cast<float>(cmd.kp[j]),
                                           static_cast<float>(cmd.kd[j])};
    }
    out->resize(go1::kLowCmdSize);
    go1::EncodeLowCmd(c, std::span<uint8_t, go1::kLowCmdSize>(out->data(), go1::kLowCmdSize),
                      crc_xor_);
  }
  std::string DecodeState(std::span<const uint8_t> in, RobotState* out) override {
    if (auto e = go1::DecodeLowState(in, &st_, crc_xor_); !e.empty()) return e;
    out->quaternion = st_.quaternion;
    out->gyro = st_.gyroscope;
    out->rpy = st_.rpy;
    for (int j = 0; j < kNumJoints; ++j) {
      const auto& m = st_.motor[go1::WireMotorOfJoint(j)];
      out->q[j] = m.q;
      out->dq[j] = m.dq;
      out->tau[j] = m.tau_est;
    }
    for (int leg = 0; leg < kNumLegs; ++leg) out->foot_force[leg] = st_.foot_force[leg ^ 1];
    return "";
  }

 private:
  bool crc_xor_;
  go1::LowState st_;
};

class Stoch5Codec : public LinkCodec {
 public:
  std::string name() const override { return "stoch5"; }
  void EncodeCommand(const JointCommand& cmd, uint32_t seq, std::vector<uint8_t>* out) override {
    stoch5::Command c;
    c.sequence = seq;
    c.flags = cmd.damping ? stoch5::kFlagDamping : 0;
    for (int j = 0; j < kNumJoints; ++j) {
      c.q[j] = static_cast<float>(cmd.q[j]);
      c.kp[j] = static_cast<float>(cmd.kp[j]);
      c.kd[j] = static_cast<float>(cmd.kd[j]);
    }
    out->resize(stoch5::kCommandSize);
    stoch5::EncodeCommand(c, std::span<uint8_t, stoch5::kCommandSize>(out->data(), stoch5::kCommandSize));
  }
  std::string DecodeState(std::span<const uint8_t> in, RobotState* out) override {
    stoch5::State s;
    if (auto e = stoch5::DecodeState(in, &s); !e.empty()) return e;
    out->quaternion = s.quaternion;
    out->gyro = s.gyro;
    out->rpy = s.rpy;
    for (int j = 0; j < kNumJoints; ++j) {
      out->q[j] = s.q[j];
      out->dq[j] = s.dq[j];
      out->tau[j] = s.tau[j];
    }
    out->foot_force = s.foot_force;
    return "";
  }
};

}  // namespace

std::unique_ptr<LinkCodec> MakeGo1Codec(bool crc_xor) { return std::make_unique<Go1Codec>(crc_xor); }
std::unique_ptr<LinkCodec> MakeStoch5Codec() { return std::make_unique<Stoch5Codec>(); }
std::unique_ptr<LinkCodec> MakeCodec(const std::string& robot, const proto::LinkConfig& link) {
  if (robot == "go1") return MakeGo1Codec(link.go1_crc_xor());
  if (robot == "stoch5") return MakeStoch5Codec();
  throw ConfigError("robot must be 'go1' or 'stoch5', got '" + robot + "'");
}

UdpLinkBackend::UdpLinkBackend(const proto::LinkConfig& config, std::unique_ptr<LinkCodec> codec)
    : config_(config), codec_(std::move(codec)) {
  if (!(config.rate_hz() > 0 && config.rate_hz() <= 5000))
    throw ConfigError("link.rate_hz must be in (0, 5000], got " + std::to_string(config.rate_hz()));
  if (config.robot_port() == 0 || config.robot_port() > 65535)
    throw ConfigError("link.robot_port must be in [1, 65535]");
  if (!(config.state_timeout_s() > 0)) throw ConfigError("link.state_timeout_s must be > 0");
  // Until the daemon commands anything: zero stiffness, zero damping (the motors are passive).
  command_.kp.fill(0);
  command_.kd.fill(0);
}

UdpLinkBackend::~UdpLinkBackend() { Stop(); }

void UdpLinkBackend::Start() {
  if (running_) return;
  robot_ = ResolveIpv4(config_.robot_host(), static_cast<uint16_t>(config_.robot_port()));
  socket_.Open("0.0.0.0", static_cast<uint16_t>(config_.local_port()));
  running_ = true;
  thread_ = std::thread([this] { Loop(); });
  log::Get("link")->info("{} link to {} from local port {} at {} Hz", codec_->name(),
                         FormatAddress(robot_), socket_.local_port(), config_.rate_hz());
}

void UdpLinkBackend::Stop() {
  if (!running_.exchange(false)) return;
  if (thread_.joinable()) thread_.join();
  socket_.Close();
}

bool UdpLinkBackend::ReadState(RobotState* out) {
  std::lock_guard<std::mutex> lock(mu_);
  if (!have_state_) return false;
  if (MonotonicSeconds() - state_.receive_time_s > config_.state_timeout_s()) return false;
  *out = state_;
  return true;
}

void UdpLinkBackend::WriteCommand(const JointCommand& cmd) {
  std::lock_guard<std::mutex> lock(mu_);
  command_ = cmd;
}

LinkCounters UdpLinkBackend::counters() const {
  std::lock_guard<std::mutex> lock(mu_);
  return counters_;
}

void UdpLinkBackend::Loop() {
  auto logger = log::Get("link");
  const auto period = std::chrono::duration<double>(1.0 / config_.rate_hz());
  auto next = std::chrono::steady_clock::now();
  std::vector<uint8_t> out;
  std::vector<uint8_t> in(2048);
  RobotState decoded;
  uint32_t seq = 0;
  uint64_t bad = 0;
  while (running_) {
    JointCommand cmd;
    {
      std::lock_guard<std::mutex> lock(mu_);
      cmd = command_;
    }
    codec_->EncodeCommand(cmd, ++seq, &out);
    const bool sent = socket_.SendTo(robot_, out);
    // Drain every state packet that arrived; keep the newest.
    next += std::chrono::duration_cast<std::chrono::steady_clock::duration>(period);
    while (true) {
      const double left =
          std::chrono::duration<double>(next - std::chrono::steady_clock::now()).count();
      const long n = socket_.Receive(in, left > 0 ? left : 0, nullptr);
      if (n <= 0) {
        if (left <= 0) break;
        continue;
      }
      std::string err = static_cast<size_t>(n) > in.size()
                            ? "packet of " + std::to_string(n) + " bytes is too long"
                            : codec_->DecodeState(std::span<const uint8_t>(in.data(), n), &decoded);
      std::lock_guard<std::mutex> lock(mu_);
      if (!err.empty()) {
        ++counters_.bad_packets;
        if (++bad <= 5 || bad % 1000 == 0) logger->warn("dropped state packet #{}: {}", bad, err);
        continue;
      }
      decoded.receive_time_s = MonotonicSeconds();
      decoded.packets = ++counters_.received;
      state_ = decoded;
      have_state_ = true;
    }
    std::lock_guard<std::mutex> lock(mu_);
    if (sent) ++counters_.sent; else ++counters_.send_errors;
    if (std::chrono::steady_clock::now() > next + std::chrono::milliseconds(50))
      next = std::chrono::steady_clock::now();  // fell far behind: do not burst to catch up
  }
}

}  // namespace morphd::clients
