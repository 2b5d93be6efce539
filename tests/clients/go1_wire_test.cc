#include "clients/go1_wire.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cstring>
#include <random>
#include <vector>

#include "tests/clients/go1_vectors.inc"
#include "tests/support/log_checked_test.h"

namespace morphd::clients::go1 {
namespace {

using ::testing::HasSubstr;
using Go1WireTest = testing::LogCheckedTest;

// An independent byte-wise CRC-32/MPEG-2 (poly 0x04C11DB7, init 0xFFFFFFFF, no reflection,
// no final XOR), written from the public description of the algorithm.
uint32_t Mpeg2(const std::vector<uint8_t>& bytes) {
  uint32_t crc = 0xffffffffu;
  for (uint8_t b : bytes) {
    crc ^= static_cast<uint32_t>(b) << 24;
    for (int i = 0; i < 8; ++i) crc = (crc & 0x80000000u) ? (crc << 1) ^ 0x04c11db7u : crc << 1;
  }
  return crc;
}
// The SDK feeds 32-bit little-endian words MSB first: the same as MPEG-2 over each word's
// big-endian bytes.
uint32_t Mpeg2OfWords(const uint8_t* p, size_t n_words) {
  std::vector<uint8_t> be;
  for (size_t w = 0; w < n_words; ++w)
    for (int k = 3; k >= 0; --k) be.push_back(p[4 * w + k]);
  return Mpeg2(be);
}

uint32_t U32At(const uint8_t* p) {
  uint32_t v;
  std::memcpy(&v, p, 4);
  return v;
}
float F32At(const uint8_t* p) {
  float v;
  std::memcpy(&v, p, 4);
  return v;
}

// The scene of tests/clients/go1_vectors.py (the vectors' values) as a LowState.
LowState VectorState() {
  namespace v = go1_vectors;
  LowState st;
  st.sn = v::kSn;
  st.version = v::kVersion;
  st.band_width = v::kBandWidth;
  st.quaternion = v::kQuat;
  st.gyroscope = v::kGyro;
  st.accelerometer = v::kAccel;
  st.rpy = v::kRpy;
  st.imu_temperature = v::kImuTemp;
  for (int m = 0; m < 12; ++m)
    st.motor[m] = {v::kMode, v::kQ[m], v::kDq[m], v::kDdq[m], v::kTau[m], v::kTemp[m]};
  st.foot_force = v::kFoot;
  st.foot_force_est = v::kFootEst;
  st.tick = v::kTick;
  st.wireless_remote = v::kRemote;
  st.extension = v::kExtension;
  return st;
}

// Byte-exact vectors built by tests/clients/go1_vectors.py from the public layouts alone
// (not from this encoder): morphd's encoder reproduces every byte, and its decoder reads
// every field back, for each LowState variant and for LowCmd.
TEST_F(Go1WireTest, PublicLayoutVectorsAreReproducedAndDecoded) {
  namespace v = go1_vectors;
  const LowState st = VectorState();
  const struct {
    StateVariant variant;
    std::span<const uint8_t> bytes;
  } cases[] = {
      {{StateLayout::k807, CrcRule::kXor}, v::kState807Xor},
      {{StateLayout::k807, CrcRule::kPlain}, v::kState807Plain},
      {{StateLayout::k820, CrcRule::kXor}, v::kState820Xor},
      {{StateLayout::k820, CrcRule::kPlain}, v::kState820Plain},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(VariantName(c.variant));
    std::array<uint8_t, kLowStateMaxSize> b{};
    ASSERT_EQ(EncodeLowState(st, c.variant, b), c.bytes.size());
    for (size_t i = 0; i < c.bytes.size(); ++i) ASSERT_EQ(b[i], c.bytes[i]) << "byte " << i;
    const auto matched = MatchLowState(c.bytes);
    ASSERT_TRUE(matched);
    EXPECT_EQ(*matched, c.variant);
    LowState back;
    ASSERT_EQ(DecodeLowState(c.bytes, &back, c.variant), "");
    EXPECT_EQ(back.sn, v::kSn);
    EXPECT_EQ(back.version, v::kVersion);
    EXPECT_EQ(back.band_width, v::kBandWidth);
    EXPECT_EQ(back.quaternion, v::kQuat);
    EXPECT_EQ(back.gyroscope, v::kGyro);
    EXPECT_EQ(back.accelerometer, v::kAccel);
    EXPECT_EQ(back.rpy, v::kRpy);
    EXPECT_EQ(back.imu_temperature, v::kImuTemp);
    for (int m = 0; m < 12; ++m) {
      EXPECT_EQ(back.motor[m].mode, v::kMode);
      EXPECT_EQ(back.motor[m].q, v::kQ[m]);
      EXPECT_EQ(back.motor[m].dq, v::kDq[m]);
      EXPECT_EQ(back.motor[m].ddq, v::kDdq[m]);
      EXPECT_EQ(back.motor[m].tau_est, v::kTau[m]);
      EXPECT_EQ(back.motor[m].temperature, v::kTemp[m]);
    }
    for (int m = 12; m < kNumMotors; ++m) EXPECT_EQ(back.motor[m].mode, 0);
    EXPECT_EQ(back.foot_force, v::kFoot);
    EXPECT_EQ(back.foot_force_est, v::kFootEst);
    EXPECT_EQ(back.tick, v::kTick);
    EXPECT_EQ(back.wireless_remote, v::kRemote);
    if (c.variant.layout == StateLayout::k820) {
      EXPECT_EQ(back.extension, v::kExtension);
      // The 13 bytes after the crc are not covered by it (as the public decoder reads them).
      std::vector<uint8_t> changed(c.bytes.begin(), c.bytes.end());
      changed[815] ^= 0xff;
      EXPECT_EQ(DecodeLowState(changed, &back, c.variant), "");
    }
  }

  LowCmd cmd;
  cmd.sn = v::kSn;
  cmd.version = v::kVersion;
  cmd.band_width = v::kBandWidth;
  for (int m = 0; m < 12; ++m)
    cmd.motor[m] = {kModeServo, v::kCmdQ[m], 0.f, v::kCmdTau[m], v::kCmdKp[m], v::kCmdKd[m]};
  cmd.wireless_remote = v::kCmdRemote;
  std::array<uint8_t, kLowCmdSize> b{};
  EncodeLowCmd(cmd, b);
  for (size_t i = 0; i < kLowCmdSize; ++i) ASSERT_EQ(b[i], v::kLowCmd[i]) << "byte " << i;
  LowCmd back;
  ASSERT_EQ(DecodeLowCmd(v::kLowCmd, &back), "");
  for (int m = 0; m < 12; ++m) {
    EXPECT_EQ(back.motor[m].kp, v::kCmdKp[m]);
    EXPECT_EQ(back.motor[m].kd, v::kCmdKd[m]);
    EXPECT_EQ(back.motor[m].tau, v::kCmdTau[m]);
  }
  for (int m = 12; m < kNumMotors; ++m) EXPECT_EQ(back.motor[m].mode, kModeDamping);
}

TEST_F(Go1WireTest, ReferenceCrcOfTheCheckString) {
  const std::string s = "123456789";
  EXPECT_EQ(Mpeg2(std::vector<uint8_t>(s.begin(), s.end())), 0x0376e6e7u);  // published check value
}

TEST_F(Go1WireTest, CrcOfHandVectors) {
  const uint8_t zero[4] = {0, 0, 0, 0};
  EXPECT_EQ(Crc32Words(zero, 1), 0xc704dd7bu);  // CRC-32/MPEG-2 of four zero bytes
  const uint8_t digits[8] = {'1', '2', '3', '4', '5', '6', '7', '8'};
  EXPECT_EQ(Crc32Words(digits, 2), 0xfefc54f9u);  // = MPEG-2 of "43218765"
  uint8_t ramp[16];
  for (int i = 0; i < 16; ++i) ramp[i] = static_cast<uint8_t>(i);
  EXPECT_EQ(Crc32Words(ramp, 4), 0x081b46cau);
  // Stored form: XOR 0xEDCAB9DE, rotated right by 8 (free-dog-sdk's byte shuffle).
  EXPECT_EQ(StoredCrc(0xfefc54f9u, CrcRule::kXor), 0x271336edu);
  EXPECT_EQ(StoredCrc(0xfefc54f9u, CrcRule::kPlain), 0xfefc54f9u);
  EXPECT_EQ(Crc32Words(ramp, 0), 0xffffffffu);
}

TEST_F(Go1WireTest, CrcMatchesByteWiseReferenceOnRandomWords) {
  std::mt19937 rng(7);
  std::vector<uint8_t> buf(808);
  for (auto& b : buf) b = static_cast<uint8_t>(rng());
  for (size_t n : {1u, 3u, 152u, 200u}) EXPECT_EQ(Crc32Words(buf.data(), n), Mpeg2OfWords(buf.data(), n));
}

TEST_F(Go1WireTest, JointOrderMapsToUnitreeMotorSlots) {
  // Unitree slots: FR 0-2, FL 3-5, RR 6-8, RL 9-11.
  EXPECT_EQ(WireMotorOfJoint(JointIndex(Leg::kFR, JointKind::kAbduction)), 0);
  EXPECT_EQ(WireMotorOfJoint(JointIndex(Leg::kFL, JointKind::kHip)), 4);
  EXPECT_EQ(WireMotorOfJoint(JointIndex(Leg::kRR, JointKind::kHip)), 7);
  EXPECT_EQ(WireMotorOfJoint(JointIndex(Leg::kRL, JointKind::kKnee)), 11);
  for (int j = 0; j < kNumJoints; ++j) EXPECT_EQ(JointOfWireMotor(WireMotorOfJoint(j)), j);
}

TEST_F(Go1WireTest, LowCmdBytesAtDocumentedOffsets) {
  LowCmd cmd;
  cmd.motor[0] = {kModeServo, 1.0f, 0.0f, -1.5f, 80.0f, 2.0f};
  cmd.motor[19].mode = 0x0a;
  cmd.wireless_remote[0] = 0x5a;
  std::array<uint8_t, kLowCmdSize> b{};
  EncodeLowCmd(cmd, b);
  EXPECT_EQ(b[0], 0xfe);
  EXPECT_EQ(b[1], 0xef);
  EXPECT_EQ(b[2], 0xff);
  EXPECT_EQ(b[20], 0x3a);  // bandWidth bytes 3a c0
  EXPECT_EQ(b[21], 0xc0);
  EXPECT_EQ(b[22], 0x0a);                       // motor 0 mode
  EXPECT_EQ(U32At(&b[23]), 0x3f800000u);        // q = 1.0f
  EXPECT_EQ(b[31], 0x80);                       // tau = -1.5 N m = -384/256 -> 0xfe80
  EXPECT_EQ(b[32], 0xfe);
  EXPECT_EQ(b[33], 0x00);                       // Kp 80 * 32 = 2560 = 0x0a00
  EXPECT_EQ(b[34], 0x0a);
  EXPECT_EQ(b[35], 0x20);                       // Kd 2 * 16 = 32
  EXPECT_EQ(b[36], 0x00);
  EXPECT_EQ(b[22 + 19 * 27], 0x0a);             // motor 19 mode
  EXPECT_EQ(b[566], 0x5a);                      // wirelessRemote
  // Checksum over the first 152 words, XORed and rotated, at 610.
  const uint32_t crc = Mpeg2OfWords(b.data(), 152);
  EXPECT_EQ(U32At(&b[610]), ((crc ^ 0xedcab9deu) >> 8) | ((crc ^ 0xedcab9deu) << 24));
}

TEST_F(Go1WireTest, LowCmdRoundTrip) {
  LowCmd cmd;
  for (int m = 0; m < 12; ++m) cmd.motor[m] = {kModeServo, 0.1f * m - 0.5f, 0.f, 0.25f, 40.f, 1.0f};
  cmd.sn = {0x01020304u, 7};
  std::array<uint8_t, kLowCmdSize> b{};
  EncodeLowCmd(cmd, b);
  LowCmd back;
  ASSERT_EQ(DecodeLowCmd(b, &back), "");
  EXPECT_EQ(back.sn[0], 0x01020304u);
  for (int m = 0; m < 12; ++m) {
    EXPECT_EQ(back.motor[m].mode, kModeServo);
    EXPECT_FLOAT_EQ(back.motor[m].q, cmd.motor[m].q);
    EXPECT_FLOAT_EQ(back.motor[m].tau, 0.25f);
    EXPECT_FLOAT_EQ(back.motor[m].kp, 40.f);
    EXPECT_FLOAT_EQ(back.motor[m].kd, 1.f);
  }
}

TEST_F(Go1WireTest, NonFiniteTargetsBecomeTheSdkStopValues) {
  LowCmd cmd;
  cmd.motor[3] = {kModeServo, std::nanf(""), std::nanf(""), std::nanf(""), std::nanf(""), 1.f};
  std::array<uint8_t, kLowCmdSize> b{};
  EncodeLowCmd(cmd, b);
  LowCmd back;
  ASSERT_EQ(DecodeLowCmd(b, &back), "");
  EXPECT_FLOAT_EQ(back.motor[3].q, kPosStopF);
  EXPECT_FLOAT_EQ(back.motor[3].dq, kVelStopF);
  EXPECT_EQ(back.motor[3].tau, 0.f);
  EXPECT_EQ(back.motor[3].kp, 0.f);
}

TEST_F(Go1WireTest, LowStateOffsetsAndRoundTrip) {
  LowState st;
  st.quaternion = {0.5f, 0.5f, 0.5f, 0.5f};
  st.rpy = {0.1f, -0.2f, 0.3f};
  for (int m = 0; m < 12; ++m) {
    st.motor[m].q = 0.01f * m;
    st.motor[m].dq = -0.5f * m;
    st.motor[m].tau_est = 1.25f;
  }
  st.foot_force = {10, 20, 30, -40};
  st.tick = 123456789u;
  std::array<uint8_t, kLowStateSize> b{};
  ASSERT_EQ(EncodeLowState(st, {}, b), kLowStateSize);
  EXPECT_FLOAT_EQ(F32At(&b[22]), 0.5f);            // quaternion w
  EXPECT_FLOAT_EQ(F32At(&b[22 + 40]), 0.1f);       // rpy roll
  EXPECT_FLOAT_EQ(F32At(&b[75 + 32 * 2 + 1]), 0.02f);  // motor 2 q
  EXPECT_EQ(b[739], 10);                           // footForce[0]
  EXPECT_EQ(U32At(&b[755]), 123456789u);           // tick
  EXPECT_EQ(U32At(&b[803]), StoredCrc(Mpeg2OfWords(b.data(), 200), CrcRule::kXor));
  LowState back;
  ASSERT_EQ(DecodeLowState(b, &back, {}), "");
  EXPECT_FLOAT_EQ(back.rpy[1], -0.2f);
  EXPECT_FLOAT_EQ(back.motor[11].dq, -5.5f);
  EXPECT_FLOAT_EQ(back.motor[5].tau_est, 1.25f);
  EXPECT_EQ(back.foot_force[3], -40);
  EXPECT_EQ(back.tick, 123456789u);
}

TEST_F(Go1WireTest, BadPacketsAreNamed) {
  const StateVariant v807{}, v807p{StateLayout::k807, CrcRule::kPlain};
  LowState st;
  std::array<uint8_t, kLowStateMaxSize> b{};
  EncodeLowState(st, v807, b);
  const std::span<const uint8_t> p807(b.data(), kLowStateSize);
  LowState out;
  EXPECT_THAT(DecodeLowState(p807.first(806), &out, v807),
              HasSubstr("LowState: 806 bytes, expected 807"));
  auto flipped = b;
  flipped[100] ^= 0x04;
  EXPECT_THAT(DecodeLowState(std::span<const uint8_t>(flipped.data(), kLowStateSize), &out, v807),
              HasSubstr("LowState: checksum"));
  auto head = b;
  head[1] = 0xee;
  EXPECT_THAT(DecodeLowState(std::span<const uint8_t>(head.data(), kLowStateSize), &out, v807),
              HasSubstr("bad head fe ee"));
  // A plain-CRC packet is refused by an XOR-rule reader and accepted by a plain one.
  EncodeLowState(st, v807p, b);
  EXPECT_THAT(DecodeLowState(p807, &out, v807), HasSubstr("checksum"));
  EXPECT_EQ(DecodeLowState(p807, &out, v807p), "");
  LowCmd c;
  EXPECT_THAT(DecodeLowCmd(p807, &c), HasSubstr("LowCmd: 807 bytes, expected 614"));
  // An 820-byte packet read as the 807 layout, and sizes no layout has.
  EncodeLowState(st, {StateLayout::k820, CrcRule::kPlain}, b);
  EXPECT_THAT(DecodeLowState(b, &out, v807), HasSubstr("LowState: 820 bytes, expected 807"));
  std::string why;
  EXPECT_FALSE(MatchLowState(std::span<const uint8_t>(b.data(), 700), &why));
  EXPECT_THAT(why, HasSubstr("700 bytes, expected 807 or 820"));
}

TEST_F(Go1WireTest, EachVariantRoundTripsAndIsMatchedAsItself) {
  LowState st;
  st.rpy = {0.25f, 0.f, 0.f};
  st.tick = 4242;
  for (int i = 0; i < 13; ++i) st.extension[i] = static_cast<uint8_t>(0xa0 + i);
  for (const StateVariant v : kStateVariants) {
    SCOPED_TRACE(VariantName(v));
    std::array<uint8_t, kLowStateMaxSize> b{};
    const size_t n = EncodeLowState(st, v, b);
    ASSERT_EQ(n, StateSize(v.layout));
    const std::span<const uint8_t> packet(b.data(), n);
    std::string why;
    const auto m = MatchLowState(packet, &why);
    ASSERT_TRUE(m) << why;
    EXPECT_EQ(*m, v);
    LowState back;
    ASSERT_EQ(DecodeLowState(packet, &back, v), "");
    EXPECT_FLOAT_EQ(back.rpy[0], 0.25f);
    EXPECT_EQ(back.tick, 4242u);
    EXPECT_EQ(back.extension[12], v.layout == StateLayout::k820 ? 0xac : 0x00);
    // The other rule of the same layout fails, naming the rule it tried.
    const StateVariant other{v.layout, v.crc == CrcRule::kXor ? CrcRule::kPlain : CrcRule::kXor};
    EXPECT_THAT(DecodeLowState(packet, &back, other), HasSubstr("checksum"));
    auto bad = b;
    bad[803] ^= 1;
    EXPECT_FALSE(MatchLowState(std::span<const uint8_t>(bad.data(), n), &why));
    EXPECT_THAT(why, HasSubstr("matches neither the XOR rule"));
  }
  EXPECT_EQ(ParseVariant("820-plain"), (StateVariant{StateLayout::k820, CrcRule::kPlain}));
  EXPECT_FALSE(ParseVariant("820"));
  std::array<uint8_t, kLowStateSize> small{};
  EXPECT_EQ(EncodeLowState(st, {StateLayout::k820, CrcRule::kPlain}, small), 0u);
}

}  // namespace
}  // namespace morphd::clients::go1
