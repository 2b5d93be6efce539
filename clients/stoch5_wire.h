// Stoch 5 low-level UDP wire format: morphd's own documented fixed binary layout (the paper's
// robot uses ROS 2 topics; why this is UDP and not DDS: clients/README.md). All fields
// little-endian, IEEE floats, joints in morphd's order (proto/joints.h), sizes multiples of 4.
//
// Layout version 1. The version is the magic's last character ("S5C1", "S5S1"); a change of
// any field, size or meaning gets a new version (and new magics), and a daemon refuses a
// version it does not speak by name ("layout version 2 ... speaks version 1"). Version 1 is
// the only one so far (morphd, 2026; clients/README.md keeps the history).
//
// Command, robot daemon -> robot, 176 bytes:
//   0 magic "S5C1" (u32 0x31433553), 4 sequence u32, 8 flags u32 (bit 0: damping),
//   12 q[12] f32 rad, 60 kp[12] f32 N m/rad, 108 kd[12] f32 N m s/rad, 156 reserve 16,
//   172 crc u32
// State, robot -> daemon, 268 bytes:
//   0 magic "S5S1" (u32 0x31533553), 4 sequence u32, 8 robot time u64 us,
//   16 quaternion (w,x,y,z) f32x4, 32 gyro f32x3 rad/s, 44 accel f32x3 m/s^2, 56 rpy f32x3 rad,
//   68 q[12] f32 rad, 116 dq[12] f32 rad/s, 164 tau[12] f32 N m, 212 foot force f32x4 N,
//   228 reserve 36, 264 crc u32
// crc: the same CRC-32 as Go1's (clients/go1_wire.h Crc32Words) over every word before it,
// stored plain (no XOR). Pure functions; never throw.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

#include "proto/joints.h"

namespace morphd::clients::stoch5 {

inline constexpr std::size_t kCommandSize = 176;
inline constexpr std::size_t kStateSize = 268;
inline constexpr uint32_t kCommandMagic = 0x31433553;  // "S5C1"
inline constexpr uint32_t kStateMagic = 0x31533553;    // "S5S1"
inline constexpr uint32_t kFlagDamping = 1;
inline constexpr int kLayoutVersion = 1;

struct Command {
  uint32_t sequence = 0;
  uint32_t flags = 0;
  std::array<float, kNumJoints> q{}, kp{}, kd{};
};

struct State {
  uint32_t sequence = 0;
  uint64_t time_us = 0;
  std::array<float, 4> quaternion{1, 0, 0, 0};
  std::array<float, 3> gyro{}, accel{}, rpy{};
  std::array<float, kNumJoints> q{}, dq{}, tau{};
  std::array<float, 4> foot_force{};
};

void EncodeCommand(const Command& c, std::span<uint8_t, kCommandSize> out);
void EncodeState(const State& s, std::span<uint8_t, kStateSize> out);
// "" on success, else what was wrong ("Stoch5 state: 12 bytes, expected 268").
std::string DecodeCommand(std::span<const uint8_t> in, Command* out);
std::string DecodeState(std::span<const uint8_t> in, State* out);

}  // namespace morphd::clients::stoch5
