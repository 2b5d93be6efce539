// The datagram envelope, the TCP framing and the seed rule of proto/wire.h.
#include "proto/wire.h"

#include <gtest/gtest.h>

#include <cctype>
#include <cstdlib>
#include <fstream>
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

std::string Hex(const std::string& s) {
  static const char* d = "0123456789abcdef";
  std::string out;
  for (unsigned char c : s) {
    out.push_back(d[c >> 4]);
    out.push_back(d[c & 15]);
  }
  return out;
}

// The vectors of proto/README.md ("Worked example"), byte for byte.
TEST_F(WireTest, ReadmeVectorsAreWhatTheCodeWrites) {
  proto::ControlMessage m;
  auto* h = m.mutable_hello();
  h->set_protocol_version(1);
  h->set_client_name("kat");
  auto* p = h->mutable_profile();
  p->set_body_length(0.40);
  p->set_body_width(0.13);
  p->set_abduction_length(0.08);
  p->set_thigh_length(0.23);
  p->set_shank_length(0.24);
  p->set_base_mass(4.80);
  p->set_abduction_mass(0.51);
  p->set_thigh_mass(0.89);
  p->set_shank_mass(0.16);
  h->set_layout_version(2);
  h->set_robot_name("go1");
  std::string frame;
  AppendFrame(m, &frame);
  EXPECT_EQ(Hex(frame),
            "000000630a61080112036b61741a51099a9999999999d93f11a4703d0ad7a3c03f197b14ae47e17ab43f"
            "21713d0ad7a370cd3f29b81e85eb51b8ce3f3133333333333313403952b81e85eb51e03f417b14ae47e1"
            "7aec3f497b14ae47e17ac43f28023203676f31");
  proto::Observation o;
  o.set_sequence(1);
  o.set_client_send_time_us(1000);
  for (float v : {0.5f, 0.f, 0.f}) o.add_command(v);
  for (float v : {0.5f, 0.f, 0.f}) o.add_gait(v);
  SessionKey key;
  for (size_t i = 0; i < key.size(); ++i) key[i] = static_cast<uint8_t>(i);
  std::string d;
  SealDatagram(DatagramKind::kObservation, 0x0123456789abcdefull, key, o.SerializeAsString(), &d);
  EXPECT_EQ(Hex(d.substr(0, kHeaderSize)), "4d440101efcdab8967452301");
  EXPECT_EQ(Hex(d.substr(kHeaderSize, d.size() - kHeaderSize - kTagSize)),
            "080110e807220c0000003f00000000000000002a0c0000003f0000000000000000");
  EXPECT_EQ(Hex(d.substr(d.size() - kTagSize)),
            "4c578680f283139cddaa6f6c3d00e557eb4d0a701771293bddd3d4d23c7a8f4f");
  std::string_view payload;
  EXPECT_EQ(OpenDatagram(Bytes(d), key, &payload), DatagramError::kNone);
  EXPECT_EQ(RequestSeed(0x0123456789abcdefull, 1), 0x4a0fab93cd1a3b84ull);
}

// The field-number tables of proto/README.md agree with the messages ("| 3 `profile` |" rows).
TEST_F(WireTest, ReadmeFieldNumbersMatchTheProto) {
  std::ifstream f(std::string(MORPHD_SOURCE_DIR) + "/proto/README.md");
  ASSERT_TRUE(f) << "proto/README.md not found";
  std::string line;
  const google::protobuf::Descriptor* table = nullptr;
  int rows = 0;
  while (std::getline(f, line)) {
    if (line.rfind("| Hello field |", 0) == 0) table = proto::Hello::descriptor();
    else if (line.rfind("| SessionInfo field |", 0) == 0) table = proto::SessionInfo::descriptor();
    else if (line.rfind("| field |", 0) == 0) table = nullptr;  // other tables: datagram payloads
    if (!table || line.size() < 4 || line[0] != '|' || !std::isdigit(static_cast<unsigned char>(line[2])))
      continue;
    const int number = std::atoi(line.c_str() + 2);
    const size_t a = line.find('`'), b = line.find('`', a + 1);
    ASSERT_NE(b, std::string::npos) << line;
    const std::string name = line.substr(a + 1, b - a - 1);
    const auto* field = table->FindFieldByName(name);
    ASSERT_NE(field, nullptr) << table->name() << " has no field " << name;
    EXPECT_EQ(field->number(), number) << table->name() << "." << name;
    ++rows;
  }
  EXPECT_EQ(rows, proto::Hello::descriptor()->field_count() +
                      proto::SessionInfo::descriptor()->field_count())
      << "every Hello and SessionInfo field is in the README";
}

}  // namespace
}  // namespace morphd::wire
