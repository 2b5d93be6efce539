// `morphd-robot --probe` on what a user may meet first: nothing there, a robot whose packets no
// known variant accepts, a config without a port to listen on. (The probe of each simulated
// robot variant that decodes is in tests/sim/bridge/.)
#include "clients/probe.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "clients/go1_wire.h"
#include "clients/udp_socket.h"
#include "proto/textproto.h"
#include "tests/support/log_checked_test.h"

namespace morphd::clients {
namespace {

using ::testing::HasSubstr;
using ProbeTest = morphd::testing::LogCheckedTest;

uint16_t FreeUdpPort() {
  UdpSocket s;
  s.Open("127.0.0.1", 0);
  return s.local_port();
}

proto::RobotDaemonConfig ProbeConfig(uint16_t port) {
  proto::RobotDaemonConfig cfg;
  cfg.set_robot("go1");
  cfg.mutable_link()->set_local_port(port);
  return cfg;
}

TEST_F(ProbeTest, NothingThereIsReportedNotHung) {
  ProbeOptions opt;
  opt.wait_s = 0.2;
  opt.bind_host = "127.0.0.1";
  std::string report;
  EXPECT_EQ(RunProbe(ProbeConfig(FreeUdpPort()), opt, &report), 1);
  EXPECT_THAT(report, HasSubstr("no packet in 0.2 s"));
}

TEST_F(ProbeTest, UnknownFirmwareIsNamedWithWhatWasWrong) {
  const uint16_t port = FreeUdpPort();
  std::atomic<bool> run{true};
  std::thread robot([&] {  // 820-byte states whose checksum neither rule gives, at ~1 kHz
    UdpSocket s;
    s.Open("127.0.0.1", 0);
    const sockaddr_in to = ResolveIpv4("127.0.0.1", port);
    std::array<uint8_t, go1::kLowStateMaxSize> b{};
    const size_t n = go1::EncodeLowState(go1::LowState{}, {go1::StateLayout::k820, go1::CrcRule::kPlain}, b);
    b[804] ^= 0x33;
    while (run) {
      s.SendTo(to, std::span<const uint8_t>(b.data(), n));
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  });
  ProbeOptions opt;
  opt.listen_s = 0.3;
  opt.bind_host = "127.0.0.1";
  std::string report;
  const int rc = RunProbe(ProbeConfig(port), opt, &report);
  run = false;
  robot.join();
  EXPECT_EQ(rc, 1);
  EXPECT_THAT(report, HasSubstr("sizes: 820 x"));
  EXPECT_THAT(report, HasSubstr("decoded 0"));
  EXPECT_THAT(report, HasSubstr("no state decoded"));
  EXPECT_THAT(report, HasSubstr("matches neither the XOR rule"));
}

TEST_F(ProbeTest, ConfigWithoutAListeningPortIsAConfigError) {
  std::string report;
  try {
    RunProbe(ProbeConfig(0), ProbeOptions{}, &report);
    ADD_FAILURE() << "no error";
  } catch (const ConfigError& e) {
    EXPECT_THAT(e.what(), HasSubstr("--probe listens on link.local_port, which is 0"));
  }
  auto cfg = ProbeConfig(FreeUdpPort());
  cfg.mutable_link()->set_go1_state("808-xor");
  EXPECT_THROW(RunProbe(cfg, ProbeOptions{}, &report), ConfigError);
}

}  // namespace
}  // namespace morphd::clients
