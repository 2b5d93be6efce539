#!/usr/bin/env python3
"""Byte-exact Go1 test vectors, built from the public descriptions of the wire format alone.

Independent of morphd's C++ encoder: every field is packed here with `struct` at the offsets
the public sources document, and the checksum is computed here from the algorithm's
description. The sources (clients/README.md has the full list):
  - unitree_legged_sdk v3.8 include/unitree_legged_sdk/comm.h: the field order of LowCmd and
    LowState (uncompressed structs; the wire form is shorter);
  - free-dog-sdk (Bin4ry/free-dog-sdk, ucl/lowCmd.py, ucl/common.py): the 614-byte LowCmd, the
    807-byte LowState size, the CRC (poly 0x04C11DB7 over little-endian words fed MSB first)
    and its "encryptCrc" step (XOR 0xEDCAB9DE, bytes stored in the order 1, 2, 3, 0);
  - TorrisBabelEI/Robotic-Dog-Tracking-Interface experiment/decode_native_go1_pcap.py (captures
    of a Go1 on SDK 3.8.6): the compressed offsets and scales (motor state 32 bytes at 75,
    ddq/tauEst int16 with tauEst in 1/256 N m, tick at 755, wirelessRemote at 759, crc at 803
    over bytes 0..799 for LowState and over 0..607 for LowCmd, kp 1/32, kd 1/16, tau 1/256),
    and the 820-byte LowState: the same 807 bytes with a plain CRC, then 13 bytes not covered.

Run:  python3 tests/clients/go1_vectors.py > tests/clients/go1_vectors.inc
      python3 tests/clients/go1_vectors.py --check tests/clients/go1_vectors.inc  (ctest does)
The values are chosen exactly representable (float32, and the fixed-point scales), so that a
correct encoder reproduces the bytes exactly; raw motor fields (q_raw, dq_raw, ddq_raw) repeat
q, dq, ddq and BMS and reserve bytes are zero, which is what morphd writes for them.
"""
import struct
import sys

POLY = 0x04C11DB7
XOR = 0xEDCAB9DE


def crc_words(data):
    """CRC-32, MSB first, init all ones, no final XOR, over whole little-endian 32-bit words."""
    crc = 0xFFFFFFFF
    for i in range(0, len(data) - len(data) % 4, 4):
        word = struct.unpack_from('<I', data, i)[0]
        for bit in range(31, -1, -1):
            top = (crc >> 31) & 1
            crc = (crc << 1) & 0xFFFFFFFF
            if top ^ ((word >> bit) & 1):
                crc ^= POLY
    return crc


def stored(crc, rule):
    """The crc field's four bytes under `rule` ('xor': the SDK's transform; 'plain')."""
    if rule == 'plain':
        return struct.pack('<I', crc)
    b = struct.pack('<I', crc ^ XOR)
    return bytes([b[1], b[2], b[3], b[0]])


# --- the scene every vector carries -------------------------------------------------------
SN = (0x04030104, 0x00000017)         # SN words (free-dog-sdk decode_sn: type 4 = Go1, model 3 = EDU)
VERSION = (0x00030801, 0x00060803)
BAND_WIDTH = 0xC03A
QUAT = (0.9921875, 0.0625, -0.09375, 0.03125)
GYRO = (0.015625, -0.03125, 0.5)
ACCEL = (0.25, -0.5, 9.8125)
RPY = (0.125, -0.1875, 1.5)
IMU_TEMP = 41
# Legs in wire order FR, FL, RR, RL; joints abduction (hip), thigh, calf.
Q = (-0.09375, 0.8125, -1.5, 0.09375, 0.8125, -1.5, -0.09375, 1.0, -1.5, 0.09375, 1.0, -1.5)
DQ = tuple((i - 5.5) * 0.0625 for i in range(12))
DDQ = tuple(int((i - 6) * 3) for i in range(12))
TAU = tuple((i - 4) * 0.5 + 0.00390625 * i for i in range(12))  # multiples of 1/256 N m
TEMP = tuple(30 + i for i in range(12))
MODE = 0x0A
FOOT = (101, 202, -303, 404)
FOOT_EST = (11, 22, 33, -44)
TICK = 123456
REMOTE = bytes([0x55, 0x51] + [i for i in range(38)])
EXTENSION = bytes(range(0xE0, 0xED))  # 13 bytes after the crc of the 820-byte layout

# LowCmd scene: per joint (wire order) q, dq, tau, kp, kd, all exactly representable.
CMD_Q = Q
CMD_DQ = tuple(0.0 for _ in range(12))
CMD_TAU = tuple(-0.5 + 0.25 * i for i in range(12))
CMD_KP = tuple(20.0 + 2.5 * i for i in range(12))
CMD_KD = tuple(0.5 + 0.0625 * i for i in range(12))
CMD_REMOTE = bytes([0x5A] + [0] * 39)


def header(level=0xFF):
    return (b'\xfe\xef' + struct.pack('<BB', level, 0) + struct.pack('<II', *SN) +
            struct.pack('<II', *VERSION) + struct.pack('<H', BAND_WIDTH))


def low_state(layout, rule):
    p = bytearray(header())
    assert len(p) == 22
    p += struct.pack('<4f3f3f3fb', *QUAT, *GYRO, *ACCEL, *RPY, IMU_TEMP)
    assert len(p) == 75
    for m in range(20):
        if m < 12:
            tau = round(TAU[m] * 256)
            p += struct.pack('<BffhhffhB8x', MODE, Q[m], DQ[m], DDQ[m], tau, Q[m], DQ[m], DDQ[m],
                             TEMP[m] & 0xFF)
        else:
            p += bytes(32)
    assert len(p) == 715
    p += bytes(24)  # BMS
    p += struct.pack('<4h', *FOOT) + struct.pack('<4h', *FOOT_EST)
    assert len(p) == 755
    p += struct.pack('<I', TICK) + REMOTE + struct.pack('<I', 0)
    assert len(p) == 803
    p += stored(crc_words(p[:800]), rule)
    if layout == 820:
        p += EXTENSION
    assert len(p) == layout
    return bytes(p)


def low_cmd():
    p = bytearray(header())
    for m in range(20):
        if m < 12:
            p += struct.pack('<BffhHH12x', MODE, CMD_Q[m], CMD_DQ[m], round(CMD_TAU[m] * 256),
                             round(CMD_KP[m] * 32), round(CMD_KD[m] * 16))
        else:
            p += bytes(27)  # mode 0x00 in the slots no Go1 motor answers (clients/README.md)
    assert len(p) == 562
    p += bytes(4) + CMD_REMOTE + bytes(4)  # bms off + reserve, remote, reserve
    assert len(p) == 610
    p += stored(crc_words(p[:608]), 'xor')
    assert len(p) == 614
    return bytes(p)


def c_floats(xs):
    return '{' + ', '.join(float(x).hex() + 'f' for x in xs) + '}'


def c_ints(xs):
    return '{' + ', '.join(str(int(x)) for x in xs) + '}'


def c_bytes(name, data):
    lines = [f'inline constexpr std::array<uint8_t, {len(data)}> {name} = {{{{']
    for i in range(0, len(data), 16):
        lines.append('    ' + ', '.join(f'0x{b:02x}' for b in data[i:i + 16]) + ',')
    lines.append('}};')
    return '\n'.join(lines)


def render():
    out = ['// Generated by tests/clients/go1_vectors.py from the public Go1 layouts; do not edit.',
           '// Regenerate: python3 tests/clients/go1_vectors.py > tests/clients/go1_vectors.inc',
           '#pragma once',
           '#include <array>',
           '#include <cstdint>',
           '',
           'namespace go1_vectors {',
           f'inline constexpr std::array<uint32_t, 2> kSn = {c_ints(SN)};',
           f'inline constexpr std::array<uint32_t, 2> kVersion = {c_ints(VERSION)};',
           f'inline constexpr uint16_t kBandWidth = {BAND_WIDTH};',
           f'inline constexpr std::array<float, 4> kQuat = {c_floats(QUAT)};',
           f'inline constexpr std::array<float, 3> kGyro = {c_floats(GYRO)};',
           f'inline constexpr std::array<float, 3> kAccel = {c_floats(ACCEL)};',
           f'inline constexpr std::array<float, 3> kRpy = {c_floats(RPY)};',
           f'inline constexpr int8_t kImuTemp = {IMU_TEMP};',
           f'inline constexpr uint8_t kMode = {MODE};',
           f'inline constexpr std::array<float, 12> kQ = {c_floats(Q)};',
           f'inline constexpr std::array<float, 12> kDq = {c_floats(DQ)};',
           f'inline constexpr std::array<float, 12> kDdq = {c_floats(DDQ)};',
           f'inline constexpr std::array<float, 12> kTau = {c_floats(TAU)};',
           f'inline constexpr std::array<int8_t, 12> kTemp = {c_ints(TEMP)};',
           f'inline constexpr std::array<int16_t, 4> kFoot = {c_ints(FOOT)};',
           f'inline constexpr std::array<int16_t, 4> kFootEst = {c_ints(FOOT_EST)};',
           f'inline constexpr uint32_t kTick = {TICK};',
           f'inline constexpr std::array<uint8_t, 40> kRemote = {c_ints(REMOTE)};',
           f'inline constexpr std::array<uint8_t, 13> kExtension = {c_ints(EXTENSION)};',
           f'inline constexpr std::array<float, 12> kCmdQ = {c_floats(CMD_Q)};',
           f'inline constexpr std::array<float, 12> kCmdTau = {c_floats(CMD_TAU)};',
           f'inline constexpr std::array<float, 12> kCmdKp = {c_floats(CMD_KP)};',
           f'inline constexpr std::array<float, 12> kCmdKd = {c_floats(CMD_KD)};',
           f'inline constexpr std::array<uint8_t, 40> kCmdRemote = {c_ints(CMD_REMOTE)};',
           '']
    for layout in (807, 820):
        for rule in ('xor', 'plain'):
            out.append(c_bytes(f'kState{layout}{rule.capitalize()}', low_state(layout, rule)))
    out.append(c_bytes('kLowCmd', low_cmd()))
    out.append('}  // namespace go1_vectors')
    return '\n'.join(out) + '\n'


def main():
    # Self-checks of the CRC against CRC-32/MPEG-2 (the same CRC fed with each word's bytes
    # most significant first): its published check value 0x0376E6E7 of "123456789" cannot be
    # fed as whole words, so use "1234" + "5678" fed as the words "4321", "8765".
    assert crc_words(struct.pack('<I', 0)) == 0xC704DD7B  # MPEG-2 of four zero bytes
    assert crc_words(b'12345678') == 0xFEFC54F9  # MPEG-2 of "43218765"
    text = render()
    if len(sys.argv) == 3 and sys.argv[1] == '--check':
        with open(sys.argv[2]) as f:
            if f.read() != text:
                sys.exit(f'{sys.argv[2]} is stale: regenerate it with {sys.argv[0]}')
        print(f'{sys.argv[2]}: up to date (4 LowState vectors, 1 LowCmd vector)')
        return
    if len(sys.argv) != 1:
        sys.exit(f'usage: {sys.argv[0]} [--check FILE]')
    sys.stdout.write(text)


if __name__ == '__main__':
    main()
