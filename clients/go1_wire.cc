#include "clients/go1_wire.h"

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>

namespace morphd::clients::go1 {
namespace {

static_assert(std::endian::native == std::endian::little,
              "the Go1 wire codec assumes a little-endian host");

constexpr std::size_t kHeader = 22;
constexpr std::size_t kCmdMotor = 27, kStateMotor = 32;
constexpr std::size_t kCmdMotors = kHeader, kCmdBms = kCmdMotors + kNumMotors * kCmdMotor;  // 562
constexpr std::size_t kCmdRemote = kCmdBms + 4, kCmdReserve = kCmdRemote + 40;           // 566, 606
constexpr std::size_t kCmdCrc = kCmdReserve + 4;                                          // 610
static_assert(kCmdCrc + 4 == kLowCmdSize);
constexpr std::size_t kStImu = kHeader, kStMotors = kStImu + 53;                 // 75
constexpr std::size_t kStBms = kStMotors + kNumMotors * kStateMotor;             // 715
constexpr std::size_t kStFoot = kStBms + 24, kStFootEst = kStFoot + 8;          // 739, 747
constexpr std::size_t kStTick = kStFootEst + 8, kStRemote = kStTick + 4;        // 755, 759
constexpr std::size_t kStReserve = kStRemote + 40, kStCrc = kStReserve + 4;     // 799, 803
constexpr std::size_t kStExtension = kStCrc + 4;                                 // 807
static_assert(kStExtension == kLowStateSize);
static_assert(kStExtension + kStateExtensionSize == kLowState820Size);
constexpr std::size_t kCmdCrcWords = kCmdCrc / 4, kStCrcWords = kStReserve / 4 + 1;  // 152, 200
static_assert(kStCrcWords == 200 && kCmdCrcWords == 152);

template <typename T>
void Put(uint8_t* p, T v) {
  std::memcpy(p, &v, sizeof(T));
}
template <typename T>
T Get(const uint8_t* p) {
  T v;
  std::memcpy(&v, p, sizeof(T));
  return v;
}

// Fixed point with saturation; NaN encodes as 0 (a NaN never reaches a motor through this).
template <typename I>
I ToFixed(float v, float scale) {
  if (!std::isfinite(v)) return 0;
  const double x = std::round(static_cast<double>(v) * scale);
  constexpr double lo = static_cast<double>(std::numeric_limits<I>::min());
  constexpr double hi = static_cast<double>(std::numeric_limits<I>::max());
  return static_cast<I>(x < lo ? lo : (x > hi ? hi : x));
}

void PutHeader(uint8_t* p, uint8_t level, const std::array<uint32_t, 2>& sn,
               const std::array<uint32_t, 2>& version, uint16_t band_width) {
  p[0] = 0xfe;
  p[1] = 0xef;
  p[2] = level;
  p[3] = 0;
  Put(p + 4, sn[0]);
  Put(p + 8, sn[1]);
  Put(p + 12, version[0]);
  Put(p + 16, version[1]);
  Put(p + 20, band_width);
}

std::string Hex(uint32_t v) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%08x", v);
  return b;
}

std::string CheckHead(const char* what, std::span<const uint8_t> in, std::size_t size) {
  char buf[160];
  if (in.size() != size) {
    std::snprintf(buf, sizeof buf, "%s: %zu bytes, expected %zu", what, in.size(), size);
    return buf;
  }
  if (in[0] != 0xfe || in[1] != 0xef) {
    std::snprintf(buf, sizeof buf, "%s: bad head %02x %02x (expected fe ef)", what, in[0], in[1]);
    return buf;
  }
  return "";
}

std::string CheckCrc(const char* what, std::span<const uint8_t> in, std::size_t words,
                     std::size_t crc_at, CrcRule rule) {
  const uint32_t want = StoredCrc(Crc32Words(in.data(), words), rule);
  const uint32_t got = Get<uint32_t>(in.data() + crc_at);
  if (want == got) return "";
  return std::string(what) + ": checksum " + Hex(got) + " != computed " + Hex(want) +
         (rule == CrcRule::kXor ? " (XOR rule)" : " (plain rule)");
}

}  // namespace

uint32_t Crc32Words(const uint8_t* data, std::size_t n_words) {
  uint32_t crc = 0xffffffffu;
  for (std::size_t w = 0; w < n_words; ++w) {
    const uint32_t word = Get<uint32_t>(data + 4 * w);
    for (int b = 31; b >= 0; --b) {
      const bool top = (crc >> 31) & 1u;
      crc <<= 1;
      if (top != static_cast<bool>((word >> b) & 1u)) crc ^= 0x04c11db7u;
    }
  }
  return crc;
}

uint32_t StoredCrc(uint32_t crc, CrcRule rule) {
  if (rule == CrcRule::kPlain) return crc;
  return std::rotr(crc ^ kCrcXor, 8);
}

std::string VariantName(StateVariant v) {
  return std::string(v.layout == StateLayout::k820 ? "820" : "807") +
         (v.crc == CrcRule::kXor ? "-xor" : "-plain");
}

std::optional<StateVariant> ParseVariant(std::string_view name) {
  for (const StateVariant& v : kStateVariants)
    if (VariantName(v) == name) return v;
  return std::nullopt;
}

const char* VariantOrigin(StateVariant v) {
  if (v == StateVariant{StateLayout::k807, CrcRule::kXor})
    return "free-dog-sdk's LowState (unitree_legged_sdk v3.8 layout, SDK checksum)";
  if (v == StateVariant{StateLayout::k820, CrcRule::kPlain})
    return "Go1 on SDK 3.8.6 (public packet-capture decoder)";
  return "no public source seen; accepted for firmware between the two known ones";
}

void EncodeLowCmd(const LowCmd& cmd, std::span<uint8_t, kLowCmdSize> out, CrcRule rule) {
  uint8_t* p = out.data();
  std::memset(p, 0, kLowCmdSize);
  PutHeader(p, cmd.level_flag, cmd.sn, cmd.version, cmd.band_width);
  for (int m = 0; m < kNumMotors; ++m) {
    uint8_t* q = p + kCmdMotors + m * kCmdMotor;
    const MotorCmd& c = cmd.motor[m];
    q[0] = c.mode;
    Put(q + 1, std::isfinite(c.q) ? c.q : kPosStopF);
    Put(q + 5, std::isfinite(c.dq) ? c.dq : kVelStopF);
    Put(q + 9, ToFixed<int16_t>(c.tau, 256.f));
    Put(q + 11, ToFixed<uint16_t>(c.kp, 32.f));
    Put(q + 13, ToFixed<uint16_t>(c.kd, 16.f));
  }
  p[kCmdBms] = cmd.bms_off;
  std::memcpy(p + kCmdRemote, cmd.wireless_remote.data(), 40);
  Put(p + kCmdCrc, StoredCrc(Crc32Words(p, kCmdCrcWords), rule));
}

std::size_t EncodeLowState(const LowState& st, StateVariant v, std::span<uint8_t> out) {
  const std::size_t size = StateSize(v.layout);
  if (out.size() < size) return 0;
  uint8_t* p = out.data();
  std::memset(p, 0, size);
  PutHeader(p, st.level_flag, st.sn, st.version, st.band_width);
  uint8_t* imu = p + kStImu;
  for (int i = 0; i < 4; ++i) Put(imu + 4 * i, st.quaternion[i]);
  for (int i = 0; i < 3; ++i) Put(imu + 16 + 4 * i, st.gyroscope[i]);
  for (int i = 0; i < 3; ++i) Put(imu + 28 + 4 * i, st.accelerometer[i]);
  for (int i = 0; i < 3; ++i) Put(imu + 40 + 4 * i, st.rpy[i]);
  Put(imu + 52, st.imu_temperature);
  for (int m = 0; m < kNumMotors; ++m) {
    uint8_t* q = p + kStMotors + m * kStateMotor;
    const MotorState& s = st.motor[m];
    q[0] = s.mode;
    Put(q + 1, s.q);
    Put(q + 5, s.dq);
    Put(q + 9, ToFixed<int16_t>(s.ddq, 1.f));
    Put(q + 11, ToFixed<int16_t>(s.tau_est, 256.f));
    Put(q + 13, s.q);   // q_raw
    Put(q + 17, s.dq);  // dq_raw
    Put(q + 21, ToFixed<int16_t>(s.ddq, 1.f));
    Put(q + 23, s.temperature);
  }
  for (int i = 0; i < 4; ++i) Put(p + kStFoot + 2 * i, st.foot_force[i]);
  for (int i = 0; i < 4; ++i) Put(p + kStFootEst + 2 * i, st.foot_force_est[i]);
  Put(p + kStTick, st.tick);
  std::memcpy(p + kStRemote, st.wireless_remote.data(), 40);
  Put(p + kStCrc, StoredCrc(Crc32Words(p, kStCrcWords), v.crc));
  if (v.layout == StateLayout::k820)
    std::memcpy(p + kStExtension, st.extension.data(), kStateExtensionSize);
  return size;
}

std::string DecodeLowCmd(std::span<const uint8_t> in, LowCmd* out, CrcRule rule) {
  if (auto e = CheckHead("LowCmd", in, kLowCmdSize); !e.empty()) return e;
  if (auto e = CheckCrc("LowCmd", in, kCmdCrcWords, kCmdCrc, rule); !e.empty()) return e;
  const uint8_t* p = in.data();
  out->level_flag = p[2];
  out->sn = {Get<uint32_t>(p + 4), Get<uint32_t>(p + 8)};
  out->version = {Get<uint32_t>(p + 12), Get<uint32_t>(p + 16)};
  out->band_width = Get<uint16_t>(p + 20);
  for (int m = 0; m < kNumMotors; ++m) {
    const uint8_t* q = p + kCmdMotors + m * kCmdMotor;
    MotorCmd& c = out->motor[m];
    c.mode = q[0];
    c.q = Get<float>(q + 1);
    c.dq = Get<float>(q + 5);
    c.tau = Get<int16_t>(q + 9) / 256.f;
    c.kp = Get<uint16_t>(q + 11) / 32.f;
    c.kd = Get<uint16_t>(q + 13) / 16.f;
  }
  out->bms_off = p[kCmdBms];
  std::memcpy(out->wireless_remote.data(), p + kCmdRemote, 40);
  return "";
}

std::optional<StateVariant> MatchLowState(std::span<const uint8_t> in, std::string* why) {
  const StateLayout layout = in.size() == kLowState820Size ? StateLayout::k820 : StateLayout::k807;
  if (auto e = CheckHead("LowState", in, StateSize(layout)); !e.empty()) {
    if (why) {
      *why = in.size() == kLowStateSize || in.size() == kLowState820Size
                 ? e
                 : "LowState: " + std::to_string(in.size()) + " bytes, expected 807 or 820";
    }
    return std::nullopt;
  }
  const uint32_t crc = Crc32Words(in.data(), kStCrcWords);
  const uint32_t got = Get<uint32_t>(in.data() + kStCrc);
  for (CrcRule rule : {CrcRule::kXor, CrcRule::kPlain})
    if (StoredCrc(crc, rule) == got) return StateVariant{layout, rule};
  if (why) {
    *why = "LowState: " + std::to_string(in.size()) + " bytes, checksum " + Hex(got) +
           " matches neither the XOR rule (" + Hex(StoredCrc(crc, CrcRule::kXor)) +
           ") nor the plain rule (" + Hex(crc) + ")";
  }
  return std::nullopt;
}

std::string DecodeLowState(std::span<const uint8_t> in, LowState* out, StateVariant v) {
  if (auto e = CheckHead("LowState", in, StateSize(v.layout)); !e.empty()) return e;
  if (auto e = CheckCrc("LowState", in, kStCrcWords, kStCrc, v.crc); !e.empty()) return e;
  const uint8_t* p = in.data();
  out->level_flag = p[2];
  out->sn = {Get<uint32_t>(p + 4), Get<uint32_t>(p + 8)};
  out->version = {Get<uint32_t>(p + 12), Get<uint32_t>(p + 16)};
  out->band_width = Get<uint16_t>(p + 20);
  const uint8_t* imu = p + kStImu;
  for (int i = 0; i < 4; ++i) out->quaternion[i] = Get<float>(imu + 4 * i);
  for (int i = 0; i < 3; ++i) out->gyroscope[i] = Get<float>(imu + 16 + 4 * i);
  for (int i = 0; i < 3; ++i) out->accelerometer[i] = Get<float>(imu + 28 + 4 * i);
  for (int i = 0; i < 3; ++i) out->rpy[i] = Get<float>(imu + 40 + 4 * i);
  out->imu_temperature = Get<int8_t>(imu + 52);
  for (int m = 0; m < kNumMotors; ++m) {
    const uint8_t* q = p + kStMotors + m * kStateMotor;
    MotorState& s = out->motor[m];
    s.mode = q[0];
    s.q = Get<float>(q + 1);
    s.dq = Get<float>(q + 5);
    s.ddq = Get<int16_t>(q + 9);
    s.tau_est = Get<int16_t>(q + 11) / 256.f;
    s.temperature = Get<int8_t>(q + 23);
  }
  for (int i = 0; i < 4; ++i) out->foot_force[i] = Get<int16_t>(p + kStFoot + 2 * i);
  for (int i = 0; i < 4; ++i) out->foot_force_est[i] = Get<int16_t>(p + kStFootEst + 2 * i);
  out->tick = Get<uint32_t>(p + kStTick);
  std::memcpy(out->wireless_remote.data(), p + kStRemote, 40);
  if (v.layout == StateLayout::k820)
    std::memcpy(out->extension.data(), p + kStExtension, kStateExtensionSize);
  else
    out->extension.fill(0);
  return "";
}

}  // namespace morphd::clients::go1
