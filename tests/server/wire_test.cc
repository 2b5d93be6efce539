// The datagram envelope, the TCP framing and the seed rule of proto/wire.h.
#include "proto/wire.h"

#include <gtest/gtest.h>

#include <string>

#include "proto/wire.pb.h"
#include "tests/support/log_checked_test.h"

namespace morphd::wire {
namespace {

class WireTest : public testing::LogCheckedTest {};

std::span<const uint8_t> Bytes(const std::string& s) {
  return {reinterpret_cast<const uint8_t*>(s.data()), s.size()};
}

TEST_F(WireTest, SealedDatagramOpensWithItsKeyOnly) {
  const SessionKey key = RandomKey();
  std::string d;
  SealDatagram(DatagramKind::kObservation, 0x0102030405060708ull, key, "payload", &d);
  ASSERT_EQ(d.size(), kHeaderSize + 7 + kTagSize);
  EXPECT_EQ(d.substr(0, 2), "MD");
  EXPECT_EQ(static_cast<uint8_t>(d[4]), 0x08);  // little-endian session id
  DatagramHeader h;
  ASSERT_EQ(PeekDatagram(Bytes(d), DatagramKind::kObservation, &h), DatagramError::kNone);
  EXPECT_EQ(h.session_id, 0x0102030405060708ull);
  std::string_view payload;
  ASSERT_EQ(OpenDatagram(Bytes(d), key, &payload), DatagramError::kNone);
  EXPECT_EQ(payload, "payload");
  EXPECT_EQ(OpenDatagram(Bytes(d), RandomKey(), &payload), DatagramError::kBadMac);
  std::string flipped = d;
  flipped[kHeaderSize + 1] ^= 1;
  EXPECT_EQ(OpenDatagram(Bytes(flipped), key, &payload), DatagramError::kBadMac);
  std::string other_session = d;
  other_session[5] ^= 1;  // the header is authenticated too
  EXPECT_EQ(OpenDatagram(Bytes(other_session), key, &payload), DatagramError::kBadMac);
}

TEST_F(WireTest, HeaderChecksNameTheirReason) {
  const SessionKey key = RandomKey();
  std::string d;
  SealDatagram(DatagramKind::kAction, 7, key, "x", &d);
  DatagramHeader h;
  EXPECT_EQ(PeekDatagram(Bytes(d), DatagramKind::kObservation, &h), DatagramError::kBadKind);
  EXPECT_EQ(PeekDatagram(Bytes(d.substr(0, 20)), DatagramKind::kAction, &h),
            DatagramError::kTooShort);
  EXPECT_EQ(PeekDatagram(Bytes(std::string(kMaxDatagram + 1, 'M')), DatagramKind::kAction, &h),
            DatagramError::kTooLong);
  std::string bad = d;
  bad[0] = 'X';
  EXPECT_EQ(PeekDatagram(Bytes(bad), DatagramKind::kAction, &h), DatagramError::kBadMagic);
  bad = d;
  bad[2] = 9;
  EXPECT_EQ(PeekDatagram(Bytes(bad), DatagramKind::kAction, &h), DatagramError::kBadVersion);
  EXPECT_EQ(DatagramErrorName(DatagramError::kBadMac), "bad_mac");
}

TEST_F(WireTest, FramesSurviveArbitrarySplitsAndOversizeIsFinal) {
  proto::ControlMessage a, b;
  a.mutable_hello()->set_client_name("robot-a");
  b.mutable_heartbeat()->set_client_time_us(42);
  std::string stream;
  AppendFrame(a, &stream);
  AppendFrame(b, &stream);
  FrameReader r;
  std::string frame;
  std::vector<proto::ControlMessage> got;
  for (char c : stream) {  // one byte at a time
    r.Append(std::string_view(&c, 1));
    while (r.Next(&frame) == FrameReader::Result::kFrame) got.emplace_back().ParseFromString(frame);
  }
  ASSERT_EQ(got.size(), 2u);
  EXPECT_EQ(got[0].hello().client_name(), "robot-a");
  EXPECT_EQ(got[1].heartbeat().client_time_us(), 42u);
  FrameReader big;
  big.Append(std::string("\x00\x01\x00\x01", 4));  // 65537 > kMaxFrame
  EXPECT_EQ(big.Next(&frame), FrameReader::Result::kOversized);
}

TEST_F(WireTest, SeedRuleMatchesTheDocumentedFormula) {
  // SplitMix64 reference values (Vigna's splitmix64.c with state 0 -> first output).
  EXPECT_EQ(SplitMix64(0), 0xE220A8397B1DCDAFull);
  EXPECT_EQ(RequestSeed(5, 9), SplitMix64(5 ^ SplitMix64(9)));
  EXPECT_NE(RequestSeed(5, 9), RequestSeed(5, 10));
  EXPECT_NE(RequestSeed(5, 9), RequestSeed(6, 9));
}

}  // namespace
}  // namespace morphd::wire
