// A robot backend over a low-level UDP link: an inner thread relays the latest joint command
// at LinkConfig.rate_hz and keeps the latest decoded state. The byte format is a LinkCodec:
// Go1 (clients/go1_wire.h, Unitree's LowCmd/LowState) or Stoch 5 (clients/stoch5_wire.h).
// Thread-safety: see clients/backend.h.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "clients/backend.h"
#include "clients/udp_socket.h"
#include "proto/client.pb.h"

namespace morphd::clients {

// Byte format of one robot's link. Implementations are stateless apart from options.
class LinkCodec {
 public:
  virtual ~LinkCodec() = default;
  virtual std::string name() const = 0;
  // Encodes `cmd` (sequence `seq`) into `out` (resized).
  virtual void EncodeCommand(const JointCommand& cmd, uint32_t seq, std::vector<uint8_t>* out) = 0;
  // Decodes a state packet; "" on success, else what was wrong.
  virtual std::string DecodeState(std::span<const uint8_t> in, RobotState* out) = 0;
};

std::unique_ptr<LinkCodec> MakeGo1Codec(bool crc_xor);
std::unique_ptr<LinkCodec> MakeStoch5Codec();
// "go1" or "stoch5"; throws ConfigError for anything else.
std::unique_ptr<LinkCodec> MakeCodec(const std::string& robot, const proto::LinkConfig& link);

class UdpLinkBackend : public RobotBackend {
 public:
  UdpLinkBackend(const proto::LinkConfig& config, std::unique_ptr<LinkCodec> codec);
  ~UdpLinkBackend() override;

  std::string name() const override { return codec_->name(); }
  void Start() override;
  void Stop() override;
  bool ReadState(RobotState* out) override;
  void WriteCommand(const JointCommand& cmd) override;
  LinkCounters counters() const override;

 private:
  void Loop();

  proto::LinkConfig config_;
  std::unique_ptr<LinkCodec> codec_;
  UdpSocket socket_;
  sockaddr_in robot_{};
  std::thread thread_;
  std::atomic<bool> running_{false};
  mutable std::mutex mu_;
  JointCommand command_;       // guarded by mu_
  bool have_state_ = false;    // guarded by mu_
  RobotState state_;           // guarded by mu_
  LinkCounters counters_;      // guarded by mu_
};

}  // namespace morphd::clients
