#include "clients/stoch5_wire.h"

#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <array>
#include <cstring>

#include "clients/go1_wire.h"
#include "tests/support/log_checked_test.h"

namespace morphd::clients::stoch5 {
namespace {

using ::testing::HasSubstr;
using Stoch5WireTest = testing::LogCheckedTest;

template <typename T>
T At(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof v);
  return v;
}

TEST_F(Stoch5WireTest, StateFieldsAtTheDocumentedOffsets) {
  State s;
  s.sequence = 77;
  s.time_us = 0x0102030405060708ull;
  s.quaternion = {0.5f, -0.5f, 0.25f, 0.75f};
  s.rpy = {0.1f, 0.2f, 0.3f};
  s.q[11] = -1.25f;
  s.dq[0] = 3.5f;
  s.tau[5] = 42.f;
  s.foot_force = {1, 2, 3, 400};
  std::array<uint8_t, kStateSize> b{};
  EncodeState(s, b);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(b.data()), 4), "S5S1");  // version 1
  EXPECT_EQ(At<uint32_t>(&b[4]), 77u);
  EXPECT_EQ(At<uint64_t>(&b[8]), 0x0102030405060708ull);
  EXPECT_EQ(At<float>(&b[16]), 0.5f);
  EXPECT_EQ(At<float>(&b[56 + 8]), 0.3f);
  EXPECT_EQ(At<float>(&b[68 + 44]), -1.25f);
  EXPECT_EQ(At<float>(&b[116]), 3.5f);
  EXPECT_EQ(At<float>(&b[164 + 20]), 42.f);
  EXPECT_EQ(At<float>(&b[212 + 12]), 400.f);
  EXPECT_EQ(At<uint32_t>(&b[264]), go1::Crc32Words(b.data(), 66));  // plain CRC
  State back;
  ASSERT_EQ(DecodeState(b, &back), "");
  EXPECT_EQ(back.time_us, s.time_us);
  EXPECT_EQ(back.q[11], -1.25f);
  EXPECT_EQ(back.foot_force[3], 400.f);
}

TEST_F(Stoch5WireTest, CommandRoundTripAndDampingFlag) {
  Command c;
  c.sequence = 9;
  c.flags = kFlagDamping;
  c.q[3] = 0.5f;
  c.kp[3] = 450.f;
  c.kd[3] = 12.f;
  std::array<uint8_t, kCommandSize> b{};
  EncodeCommand(c, b);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(b.data()), 4), "S5C1");
  EXPECT_EQ(At<uint32_t>(&b[8]), 1u);
  EXPECT_EQ(At<float>(&b[60 + 12]), 450.f);
  Command back;
  ASSERT_EQ(DecodeCommand(b, &back), "");
  EXPECT_EQ(back.flags, kFlagDamping);
  EXPECT_EQ(back.kd[3], 12.f);
}

TEST_F(Stoch5WireTest, OtherLayoutVersionsAndBadPacketsAreNamed) {
  State s;
  std::array<uint8_t, kStateSize> b{};
  EncodeState(s, b);
  State out;
  auto v2 = b;
  v2[3] = '2';  // "S5S2": a later layout this daemon does not speak
  EXPECT_THAT(DecodeState(v2, &out), HasSubstr("layout version 2 (magic S5S2); this daemon "
                                               "speaks version 1"));
  // A different size with the version-2 magic still names the version, not the size.
  EXPECT_THAT(DecodeState(std::span<const uint8_t>(v2.data(), 200), &out),
              HasSubstr("layout version 2"));
  EXPECT_THAT(DecodeState(std::span<const uint8_t>(b.data(), 100), &out),
              HasSubstr("100 bytes, expected 268"));
  auto flipped = b;
  flipped[100] ^= 1;
  EXPECT_THAT(DecodeState(flipped, &out), HasSubstr("checksum"));
  auto junk = b;
  junk[0] = 'X';
  EXPECT_THAT(DecodeState(junk, &out), HasSubstr("bad magic"));
  Command c;
  EXPECT_THAT(DecodeCommand(b, &c), HasSubstr("bad magic"));
}

}  // namespace
}  // namespace morphd::clients::stoch5
