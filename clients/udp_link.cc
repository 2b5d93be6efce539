#include "clients/udp_link.h"

#include <spdlog/spdlog.h>

#include <chrono>
#include <cmath>
#include <optional>
#include <stdexcept>

#include "clients/go1_wire.h"
#include "clients/stoch5_wire.h"
#include "proto/logging.h"
#include "proto/textproto.h"

namespace morphd::clients {
namespace {

// Over this many consecutive packets of one variant, auto-detection locks onto it.
constexpr int kLockAfterPackets = 10;

std::string HexBytes(const uint8_t* p, std::size_t n) {
  std::string s;
  for (std::size_t i = 0; i < n; ++i) s += fmt::format("{}{:02x}", i ? " " : "", p[i]);
  return s;
}

class Go1Codec : public LinkCodec {
 public:
  Go1Codec(go1::CrcRule cmd_rule, std::optional<go1::StateVariant> fixed)
      : cmd_rule_(cmd_rule), fixed_(fixed), locked_(fixed) {}
  std::string name() const override { return "go1"; }
  void EncodeCommand(const JointCommand& cmd, uint32_t, std::vector<uint8_t>* out) override {
    go1::LowCmd c;  // slots 12-19 stay mode 0x00 with zero gains
    for (int j = 0; j < kNumJoints; ++j) {
      // Damping is servo mode with zero stiffness: the same on every firmware.
      c.motor[go1::WireMotorOfJoint(j)] = {go1::kModeServo, static_cast<float>(cmd.q[j]), 0.f,
                                           0.f, static_cast<float>(cmd.kp[j]),
                                           static_cast<float>(cmd.kd[j])};
    }
    out->resize(go1::kLowCmdSize);
    go1::EncodeLowCmd(c, std::span<uint8_t, go1::kLowCmdSize>(out->data(), go1::kLowCmdSize),
                      cmd_rule_);
  }
  DecodeStatus DecodeState(std::span<const uint8_t> in, RobotState* out,
                           std::string* why) override {
    if (!locked_) {
      const auto v = go1::MatchLowState(in, why);
      ++seen_;
      if (!v) {
        run_ = 0;
        return DecodeStatus::kBad;
      }
      run_ = v == candidate_ ? run_ + 1 : 1;
      candidate_ = *v;
      if (run_ < kLockAfterPackets) {
        if (seen_ < static_cast<int>(kRefuseAfterPackets)) return DecodeStatus::kPending;
        *why = "LowState: no variant held for " + std::to_string(kLockAfterPackets) +
               " packets in a row (last " + go1::VariantName(*v) + ")";
        return DecodeStatus::kBad;
      }
      locked_ = v;
      log::Get("link")->info("go1 LowState: detected {} over {} packets: {}", go1::VariantName(*v),
                             run_, go1::VariantOrigin(*v));
    }
    if (auto e = go1::DecodeLowState(in, &st_, *locked_); !e.empty()) {
      *why = fixed_ ? e + " (link.go1_state: \"" + go1::VariantName(*fixed_) + "\")" : e;
      return DecodeStatus::kBad;
    }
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
    out->robot_clock = st_.tick;
    return DecodeStatus::kState;
  }
  std::string variant() const override {
    if (!locked_) return "";
    return fmt::format("LowState {} bytes, {} checksum ({} {}): {}", go1::StateSize(locked_->layout),
                       locked_->crc == go1::CrcRule::kXor ? "XOR" : "plain",
                       go1::VariantName(*locked_), fixed_ ? "as configured" : "detected",
                       go1::VariantOrigin(*locked_));
  }
  std::string DescribeLast() const override {
    std::string s;
    s += fmt::format("  header: levelFlag {:#04x}, SN {:08x} {:08x}, version {:08x} {:08x}, "
                     "bandWidth {:#06x}\n",
                     st_.level_flag, st_.sn[0], st_.sn[1], st_.version[0], st_.version[1],
                     st_.band_width);
    s += fmt::format("  accelerometer: {:.3f} {:.3f} {:.3f} m/s^2, IMU temperature {} C\n",
                     st_.accelerometer[0], st_.accelerometer[1], st_.accelerometer[2],
                     st_.imu_temperature);
    s += "  motor mode/temperature (wire slots 0-11, FR FL RR RL):";
    for (int m = 0; m < kNumJoints; ++m)
      s += fmt::format(" {:02x}/{}", st_.motor[m].mode, st_.motor[m].temperature);
    s += fmt::format("\n  footForceEst (FR FL RR RL): {} {} {} {}\n", st_.foot_force_est[0],
                     st_.foot_force_est[1], st_.foot_force_est[2], st_.foot_force_est[3]);
    s += fmt::format("  tick: {}\n", st_.tick);
    bool remote = false;
    for (uint8_t b : st_.wireless_remote) remote = remote || b != 0;
    s += fmt::format("  wirelessRemote: {}\n",
                     remote ? HexBytes(st_.wireless_remote.data(), 8) + " ..." : "all zero");
    if (locked_ && locked_->layout == go1::StateLayout::k820)
      s += "  bytes 807-819 (meaning unknown): " +
           HexBytes(st_.extension.data(), st_.extension.size()) + "\n";
    return s;
  }

 private:
  go1::CrcRule cmd_rule_;
  std::optional<go1::StateVariant> fixed_;   // from the config, else detected
  std::optional<go1::StateVariant> locked_;  // what is decoded now
  go1::StateVariant candidate_;
  int run_ = 0, seen_ = 0;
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
  DecodeStatus DecodeState(std::span<const uint8_t> in, RobotState* out,
                           std::string* why) override {
    if (auto e = stoch5::DecodeState(in, &s_); !e.empty()) {
      *why = e;
      return DecodeStatus::kBad;
    }
    ok_ = true;
    out->quaternion = s_.quaternion;
    out->gyro = s_.gyro;
    out->rpy = s_.rpy;
    for (int j = 0; j < kNumJoints; ++j) {
      out->q[j] = s_.q[j];
      out->dq[j] = s_.dq[j];
      out->tau[j] = s_.tau[j];
    }
    out->foot_force = s_.foot_force;
    out->robot_clock = s_.time_us;
    return DecodeStatus::kState;
  }
  std::string variant() const override {
    if (!ok_) return "";
    return fmt::format("Stoch 5 layout version {} (state magic S5S{}, {} bytes; command S5C{}, "
                       "{} bytes)",
                       stoch5::kLayoutVersion, stoch5::kLayoutVersion, stoch5::kStateSize,
                       stoch5::kLayoutVersion, stoch5::kCommandSize);
  }
  std::string DescribeLast() const override {
    std::string s;
    s += fmt::format("  accelerometer: {:.3f} {:.3f} {:.3f} m/s^2\n", s_.accel[0], s_.accel[1],
                     s_.accel[2]);
    s += fmt::format("  sequence: {}, robot time: {} us\n", s_.sequence, s_.time_us);
    return s;
  }

 private:
  stoch5::State s_;
  bool ok_ = false;
};

}  // namespace

std::unique_ptr<LinkCodec> MakeGo1Codec(bool cmd_crc_xor, const std::string& go1_state) {
  std::optional<go1::StateVariant> fixed;
  if (go1_state != "auto") {
    fixed = go1::ParseVariant(go1_state);
    if (!fixed)
      throw ConfigError("link.go1_state must be auto, 807-xor, 807-plain, 820-xor or 820-plain, "
                        "got '" + go1_state + "'");
  }
  return std::make_unique<Go1Codec>(cmd_crc_xor ? go1::CrcRule::kXor : go1::CrcRule::kPlain, fixed);
}
std::unique_ptr<LinkCodec> MakeStoch5Codec() { return std::make_unique<Stoch5Codec>(); }
std::unique_ptr<LinkCodec> MakeCodec(const std::string& robot, const proto::LinkConfig& link) {
  if (robot == "go1") return MakeGo1Codec(link.go1_crc_xor(), link.go1_state());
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

std::string UdpLinkBackend::link_error() const {
  std::lock_guard<std::mutex> lock(mu_);
  return link_error_;
}

std::string UdpLinkBackend::state_variant() const {
  std::lock_guard<std::mutex> lock(mu_);
  return variant_;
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
      std::string err;
      const DecodeStatus status =
          static_cast<size_t>(n) > in.size()
              ? (err = "packet of " + std::to_string(n) + " bytes is too long", DecodeStatus::kBad)
              : codec_->DecodeState(std::span<const uint8_t>(in.data(), n), &decoded, &err);
      std::lock_guard<std::mutex> lock(mu_);
      if (status == DecodeStatus::kPending) continue;
      if (status == DecodeStatus::kBad) {
        ++counters_.bad_packets;
        if (counters_.received == 0 && counters_.bad_packets >= kRefuseAfterPackets) {
          if (link_error_.empty()) {
            link_error_ = fmt::format(
                "the first {} {} state packets from {} all failed to decode, last: {}",
                counters_.bad_packets, codec_->name(), FormatAddress(robot_), err);
            logger->error("refusing the robot: {}", link_error_);
          }
          continue;
        }
        if (++bad <= 5 || bad % 1000 == 0) logger->warn("dropped state packet #{}: {}", bad, err);
        continue;
      }
      if (!link_error_.empty()) continue;  // refused: stays refused
      if (variant_.empty()) variant_ = codec_->variant();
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
