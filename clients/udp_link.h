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

// What one state packet gave.
enum class DecodeStatus {
  kState,    // `out` holds the robot's new state
  kPending,  // a sound packet, but the codec is still settling on the robot's variant
  kBad,      // dropped; `why` says what was wrong
};

// Byte format of one robot's link. Not thread-safe: used by the link's thread only (or by
// one probe). Go1: LowCmd's checksum rule is fixed by the config, LowState's variant is
// either fixed or detected over the first packets (clients/go1_wire.h, README.md).
class LinkCodec {
 public:
  virtual ~LinkCodec() = default;
  virtual std::string name() const = 0;
  // Encodes `cmd` (sequence `seq`) into `out` (resized).
  virtual void EncodeCommand(const JointCommand& cmd, uint32_t seq, std::vector<uint8_t>* out) = 0;
  virtual DecodeStatus DecodeState(std::span<const uint8_t> in, RobotState* out,
                                   std::string* why) = 0;
  // The state format in use, one line ("LowState 820-plain (detected): ..."); "" while not
  // yet known.
  virtual std::string variant() const = 0;
  // A few lines on the last decoded state beyond RobotState (--probe), each "  name: value".
  virtual std::string DescribeLast() const = 0;
};

// `go1_state`: "auto" or a go1::VariantName. Throws ConfigError for anything else.
std::unique_ptr<LinkCodec> MakeGo1Codec(bool cmd_crc_xor = true,
                                        const std::string& go1_state = "auto");
std::unique_ptr<LinkCodec> MakeStoch5Codec();
// "go1" or "stoch5"; throws ConfigError for anything else.
std::unique_ptr<LinkCodec> MakeCodec(const std::string& robot, const proto::LinkConfig& link);

// A link refuses the robot when this many state packets arrived and none gave a state.
inline constexpr uint64_t kRefuseAfterPackets = 50;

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
  std::string link_error() const override;
  std::string state_variant() const override;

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
  std::string link_error_;     // guarded by mu_
  std::string variant_;        // guarded by mu_
};

}  // namespace morphd::clients
