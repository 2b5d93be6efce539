// Unitree Go1 low-level UDP wire format (unitree_legged_sdk v3.8 "compressed" LowCmd/LowState,
// as documented by free-dog-sdk's reverse engineering and by a public decoder of captures from
// a Go1 on SDK 3.8.6; clients/README.md names the sources, the firmware each layout comes from,
// and what is not verified on hardware). Pure functions on byte buffers: no sockets, no
// allocation, thread-compatible. All multi-byte fields are little-endian.
//
// LowCmd, 614 bytes:                         LowState, 807 or 820 bytes:
//   0 head FE EF, 2 levelFlag FF, 3 reserve    0..22 same header
//   4 SN[2] u32, 12 version[2] u32            22 IMU: quat(w,x,y,z) f32x4, gyro f32x3,
//  20 bandWidth u16                               accel f32x3, rpy f32x3, temp i8 (53 bytes)
//  22 motorCmd[20] x 27 bytes:                75 motorState[20] x 32 bytes:
//     +0 mode u8, +1 q f32, +5 dq f32,           +0 mode u8, +1 q f32, +5 dq f32,
//     +9 tau i16 (1/256 N m), +11 Kp u16         +9 ddq i16, +11 tauEst i16 (1/256 N m),
//     (1/32 N m/rad), +13 Kd u16 (1/16            +13 q_raw f32, +17 dq_raw f32,
//     N m s/rad), +15 reserve 12                  +21 ddq_raw i16, +23 temp i8, +24 reserve 8
// 562 bms off u8 + 3 reserve                 715 BMS (24 bytes)
// 566 wirelessRemote 40                      739 footForce i16x4, 747 footForceEst i16x4
// 606 reserve u32                            755 tick u32, 759 wirelessRemote 40
// 610 crc u32                                799 reserve u32, 803 crc u32
//                                            807 (820-byte layout only) 13 bytes, meaning
//                                                unknown, not covered by the checksum
//
// Checksum: CRC-32 with polynomial 0x04C11DB7, initial 0xFFFFFFFF, no reflection, no final
// XOR, fed MSB first with the packet's little-endian 32-bit words: the 152 words before the
// crc field of LowCmd, the 200 words (bytes 0..799) before the crc field of LowState in both
// layouts. The XOR rule (SDK LowCmd, free-dog-sdk's LowState) then XORs it with 0xEDCAB9DE
// and stores it rotated right by 8 bits (free-dog-sdk's encryptCrc); the plain rule stores it
// as is (LowState from a Go1 on SDK 3.8.6). The rule is chosen per direction.
//
// Motor order on the wire is Unitree's (FR, FL, RR, RL; hip-abduction, thigh, calf); morphd's
// joint order (proto/joints.h) is FL, FR, RL, RR. Signs are the same (morphd uses Unitree's).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <string_view>

#include "proto/joints.h"

namespace morphd::clients::go1 {

inline constexpr std::size_t kLowCmdSize = 614;
inline constexpr std::size_t kLowStateSize = 807;      // free-dog-sdk's layout
inline constexpr std::size_t kLowState820Size = 820;   // SDK 3.8.6 captures
inline constexpr std::size_t kLowStateMaxSize = kLowState820Size;
inline constexpr std::size_t kStateExtensionSize = kLowState820Size - kLowStateSize;  // 13
inline constexpr int kNumMotors = 20;  // slots on the wire; the first 12 are the legs
inline constexpr uint8_t kLowLevel = 0xff;
inline constexpr uint8_t kModeServo = 0x0a;
inline constexpr uint8_t kModeDamping = 0x00;
inline constexpr uint32_t kCrcXor = 0xedcab9de;
// The SDK's "do not control this term" sentinels for q and dq.
inline constexpr float kPosStopF = 2.146e9f;
inline constexpr float kVelStopF = 16000.0f;

// How the crc field is stored (see the top of this file).
enum class CrcRule : uint8_t { kXor, kPlain };
enum class StateLayout : uint8_t { k807, k820 };
// One firmware's LowState: its layout and checksum rule.
struct StateVariant {
  StateLayout layout = StateLayout::k807;
  CrcRule crc = CrcRule::kXor;
  bool operator==(const StateVariant&) const = default;
};
inline constexpr std::array<StateVariant, 4> kStateVariants = {{
    {StateLayout::k807, CrcRule::kXor},
    {StateLayout::k807, CrcRule::kPlain},
    {StateLayout::k820, CrcRule::kXor},
    {StateLayout::k820, CrcRule::kPlain},
}};
constexpr std::size_t StateSize(StateLayout l) {
  return l == StateLayout::k820 ? kLowState820Size : kLowStateSize;
}
// "807-xor", "807-plain", "820-xor", "820-plain".
std::string VariantName(StateVariant v);
// The inverse of VariantName; nullopt for anything else.
std::optional<StateVariant> ParseVariant(std::string_view name);
// Where each variant is known from (one line, for logs and the probe).
const char* VariantOrigin(StateVariant v);

// Wire motor slot of morphd joint j (proto/joints.h order), and back.
constexpr int WireMotorOfJoint(int joint) {
  // morphd leg FL0 FR1 RL2 RR3 -> Unitree leg FR0 FL1 RR2 RL3 (swap within each pair).
  const int leg = joint / kJointsPerLeg, kind = joint % kJointsPerLeg;
  const int wire_leg = leg ^ 1;
  return wire_leg * kJointsPerLeg + kind;
}
constexpr int JointOfWireMotor(int motor) { return WireMotorOfJoint(motor); }  // involution

struct MotorCmd {
  // 0x00 also in the slots 12-19 no Go1 motor answers (free-dog-sdk writes 0x0A there): the
  // SDK's stop/damping mode is the value that cannot drive anything (clients/README.md).
  uint8_t mode = kModeDamping;
  float q = 0, dq = 0, tau = 0;  // rad, rad/s, N m
  float kp = 0, kd = 0;          // N m/rad, N m s/rad
};

struct LowCmd {
  uint8_t level_flag = kLowLevel;
  std::array<uint32_t, 2> sn{};
  std::array<uint32_t, 2> version{};
  uint16_t band_width = 0xc03a;  // the SDK's bytes 3a c0
  std::array<MotorCmd, kNumMotors> motor{};  // wire order
  uint8_t bms_off = 0;
  std::array<uint8_t, 40> wireless_remote{};
};

struct MotorState {
  uint8_t mode = 0;
  float q = 0, dq = 0, ddq = 0, tau_est = 0;  // rad, rad/s, rad/s^2, N m
  int8_t temperature = 0;                     // deg C
};

struct LowState {
  uint8_t level_flag = kLowLevel;
  std::array<uint32_t, 2> sn{};
  std::array<uint32_t, 2> version{};
  uint16_t band_width = 0;
  std::array<float, 4> quaternion{1, 0, 0, 0};  // w, x, y, z (trunk in world)
  std::array<float, 3> gyroscope{};             // rad/s, trunk frame
  std::array<float, 3> accelerometer{};         // m/s^2, trunk frame
  std::array<float, 3> rpy{};                   // rad
  int8_t imu_temperature = 0;
  std::array<MotorState, kNumMotors> motor{};   // wire order
  std::array<int16_t, 4> foot_force{};          // raw sensor units, wire leg order
  std::array<int16_t, 4> foot_force_est{};
  // The robot's counter. unitree_legged_sdk's comm.h says microseconds; a Go1 on SDK 3.8.6
  // steps it by 1 per 1 ms packet. morphd only reports its rate (--probe), never uses it as
  // time (clients/README.md).
  uint32_t tick = 0;
  std::array<uint8_t, 40> wireless_remote{};
  std::array<uint8_t, kStateExtensionSize> extension{};  // 820-byte layout only
};

// CRC-32 (poly 0x04C11DB7, init 0xFFFFFFFF, MSB first, no final XOR) of `n_words`
// little-endian 32-bit words starting at `data`.
uint32_t Crc32Words(const uint8_t* data, std::size_t n_words);
// The value stored in the crc field for a computed CRC under `rule`.
uint32_t StoredCrc(uint32_t crc, CrcRule rule);

// Writes exactly kLowCmdSize bytes (with checksum).
void EncodeLowCmd(const LowCmd& cmd, std::span<uint8_t, kLowCmdSize> out,
                  CrcRule rule = CrcRule::kXor);
// Writes StateSize(v.layout) bytes (with checksum) to the front of `out`, which must hold at
// least that many; returns the number written (0 when `out` is too small).
std::size_t EncodeLowState(const LowState& st, StateVariant v, std::span<uint8_t> out);

// Decodes a received packet. Returns "" on success, else what was wrong ("LowState: 806
// bytes, expected 807", "LowCmd: bad head fe ee", "LowState: checksum 0x... != 0x...").
// Leaves `out` unspecified on failure. Never throws.
std::string DecodeLowCmd(std::span<const uint8_t> in, LowCmd* out, CrcRule rule = CrcRule::kXor);
std::string DecodeLowState(std::span<const uint8_t> in, LowState* out, StateVariant v);

// The variant whose size, head and checksum this packet satisfies; nullopt when none does,
// with `why` (if given) naming what was wrong (size, head, or the stored checksum against
// both rules' values).
std::optional<StateVariant> MatchLowState(std::span<const uint8_t> in, std::string* why = nullptr);

}  // namespace morphd::clients::go1
